import java.lang.management.ManagementFactory;
import java.nio.file.Files;
import java.nio.file.Path;

import ai.RandomBiasedAI;
import ai.core.AI;
import jointppo.microrts.JointPPOBot;
import rts.GameState;
import rts.PhysicalGameState;
import rts.units.UnitTypeTable;

/**
 * scripts/test-bot-jar's game: JointPPOBot, built as microRTS tournaments build bots, against
 * RandomBiasedAI on MAP for at most CYCLES cycles. Prints the time from the JVM's start to the
 * bot's first move, the winner, getAction's p50, p99 and max, and the mapped files under FORBIDDEN (a prefix that no loaded
 * library may come from; the test fails on any).
 * usage: java -cp microrts.jar:Coac.jar:BOT.jar:. PlayGame MAP CYCLES FORBIDDEN...
 */
public final class PlayGame {
    public static void main(String[] args) throws Exception {
        UnitTypeTable utt = new UnitTypeTable();
        GameState gs = new GameState(PhysicalGameState.load(args[0], utt), utt);
        int cycles = Integer.parseInt(args[1]);
        AI bot = new JointPPOBot(utt);
        AI opponent = new RandomBiasedAI(utt);
        bot.reset();
        opponent.reset();
        boolean over = false;
        boolean first = true;
        java.util.List<Long> nanos = new java.util.ArrayList<>();
        while (!over && gs.getTime() < cycles) {
            long start = System.nanoTime();
            gs.issueSafe(bot.getAction(0, gs));
            nanos.add(System.nanoTime() - start);
            if (first) {
                long ms = System.currentTimeMillis() - ManagementFactory.getRuntimeMXBean().getStartTime();
                System.out.println("first move " + ms + " ms after the JVM started");
                first = false;
            }
            gs.issueSafe(opponent.getAction(1, gs));
            over = gs.cycle();
        }
        System.out.println("cycles " + gs.getTime() + " winner " + gs.winner());
        long[] sorted = nanos.stream().mapToLong(Long::longValue).sorted().toArray();
        System.out.printf(java.util.Locale.ROOT, "getAction p50 %.2f ms, p99 %.2f ms, max %.2f ms%n",
                sorted[sorted.length / 2] / 1e6, sorted[(int) Math.ceil(0.99 * sorted.length) - 1] / 1e6,
                sorted[sorted.length - 1] / 1e6);
        for (String line : Files.readAllLines(Path.of("/proc/self/maps"))) {
            for (int i = 2; i < args.length; i++) {
                if (line.contains(args[i])) {
                    System.out.println("forbidden mapping: " + line);
                }
            }
            if (line.contains("libtorch")) {
                System.out.println("forbidden mapping (libtorch): " + line);
            }
        }
    }
}
