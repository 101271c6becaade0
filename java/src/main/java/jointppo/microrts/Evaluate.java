package jointppo.microrts;

import java.nio.file.Path;
import java.util.ArrayList;
import java.util.List;
import java.util.Locale;
import java.util.Map;
import java.util.Set;
import java.util.TreeMap;

import jointppo.JointPpoException;
import rts.GameState;
import rts.units.Unit;
import rts.units.UnitTypeTable;

/**
 * Plays N games of a checkpoint ({@link JointPPOBot}) against a bot from one seat or both, in
 * microRTS's own game loop and a fresh opponent per game; prints the tally per seat and how long
 * the bot's {@code getAction} took (p50, p99, max over every cycle of every game). An opponent
 * whose {@code getAction} throws loses that game, as in microRTS's tournaments (counted and
 * printed with its exception); the bot's own failure stops the evaluation with its message.
 */
public final class Evaluate {
    static final String USAGE = """
            usage: Evaluate --checkpoint FILE | --shipped [--opponent coacai] [--games 50] [--side 0|1|both]
                            [--map 10x10] [--max-cycles N] [--temperature %s | --greedy] [--seed 0]
                            [--stall 300:3 | --stall off] [--census CYCLES]
              --shipped plays the bot as a tournament builds it by name (the committed or jar's
              model, its size-free fallback and its specialists on the maps they were trained for);
              --games is per seat; --temperature T samples from softmax(logits / T) (the
              default is every JointPPOBot's; 1: as in training; --greedy, or 0: the most
              likely actions); --seed starts the bot's random
              stream (the same seed plays the same games: screen checkpoints on one seed, report
              on another); --stall C:T: after C cycles in which no unit was made or lost and no
              hitpoint changed, the bot samples at temperature T until something does (off:
              never; the default is every JointPPOBot's); --census N prints every N cycles of
              every game each player's units and resources; --opponent takes any bot Opponent
              knows, by short name or class name, or a model file (FILE.safetensors, played by a
              JointPPOBot at the default temperature);
              --map 8x8|10x10|12x12|16x16, a competition map's name (basesWorkers8x8A,
              NoWhereToRun9x8, DoubleGame24x24, ...) or any map file (a size the model was not
              trained on is played by the bot's size-free fallback gridnet); --max-cycles
              defaults to the competition's limit for the map's size (3000 up to 8x8, 4000 up
              to 16x16, 5000 to 24x24, 6000 to 32x32, 8000 beyond)"""
            .formatted(JointPPOBot.DEFAULT_TEMPERATURE);

    private Evaluate() {}

    public static void main(String[] args) throws Exception {
        CommandLine.run(USAGE, () -> run(args));
    }

    /** The main's body: bad arguments, a checkpoint that cannot be read or cannot play the map among them, throw. */
    static void run(String[] args) throws Exception {
        CommandLine cl = new CommandLine(args, Set.of("checkpoint", "opponent", "games", "map", "max-cycles",
                "side", "temperature", "seed", "census", "stall"), Set.of("greedy", "shipped"));
        if (cl.has("shipped") == cl.has("checkpoint")) {
            throw new IllegalArgumentException("give one of --checkpoint FILE and --shipped");
        }
        boolean shipped = cl.has("shipped");
        Path checkpoint = shipped ? JointPPOBot.defaultModel() : Path.of(cl.required("checkpoint"));
        Opponent opponent = Opponent.parse(cl.get("opponent", "coacai"));
        GameMap map = GameMap.parse(cl.get("map", "10x10"));
        List<Seat> seats = Seat.parse(cl.get("side", "0"), "--side");
        int games = cl.getInt("games", 50);
        int maxCycles = cl.getInt("max-cycles", map.competitionCycles());
        int census = cl.getInt("census", 0);
        if (games < 1 || maxCycles < 1 || census < 0) {
            throw new IllegalArgumentException("--games and --max-cycles must be at least 1, --census at least 0");
        }
        if (cl.has("greedy") && cl.has("temperature")) {
            throw new IllegalArgumentException("--greedy is --temperature 0: give one of them");
        }
        float temperature = cl.has("greedy") ? 0f : cl.getFloat("temperature", JointPPOBot.DEFAULT_TEMPERATURE);
        StallBreak stall = StallBreak.parse(cl.get("stall", StallBreak.DEFAULT.text()), "--stall");
        UnitTypeTable utt = new UnitTypeTable();
        // A temperature given sets one for every model, as the system property does for a bot built by name.
        boolean oneTemperature = cl.has("greedy") || cl.has("temperature");
        Specialists specialists = shipped ? Specialists.shipped(oneTemperature) : Specialists.NONE;
        JointPPOBot bot = loadBot(utt, checkpoint, temperature, stall, specialists);
        // Each game's first call apart: it may choose and load the map's model (a tournament
        // without pre-game analysis gives it the first move's budget, not a cycle's).
        List<Long> nanos = new ArrayList<>();
        List<Long> firstCalls = new ArrayList<>();
        try {
            bot.prepareFor(map.height(), map.width());
            bot.seed(cl.getLong("seed", 0));
            for (Seat seat : seats) {
                GameRecord record = new GameRecord(games);
                int opponentCrashes = 0;
                for (int g = 0; g < games; g++) {
                    Match.Result r = Match.playFrom(seat, MicrortsHome.locate(), map, utt, bot,
                            opponent.create(utt), maxCycles, gs -> {
                                if (census > 0 && gs.getTime() % census == 0) {
                                    System.out.println("  cycle " + gs.getTime() + ": " + census(gs));
                                }
                            });
                    if (r.crashed() == seat.player()) {
                        throw new IllegalStateException("game " + (g + 1) + " as player " + seat.player()
                                + ": the bot failed at cycle " + r.cycles() + ": " + r.crash(), r.crash());
                    }
                    GameOutcome o = r.outcomeFor(seat.player());
                    List<Long> calls = r.getActionNanos().get(seat.player());
                    if (!calls.isEmpty()) {
                        firstCalls.add(calls.get(0));
                        nanos.addAll(calls.subList(1, calls.size()));
                    }
                    record.record(o);
                    String how = r.crashed() >= 0 ? " (" + opponent.cliName() + " crashed: " + r.crash() + ")" : "";
                    opponentCrashes += r.crashed() >= 0 ? 1 : 0;
                    System.out.printf(Locale.ROOT, "game %d as player %d: %s after %d cycles%s%n", g + 1,
                            seat.player(), o, r.cycles(), how);
                }
                System.out.printf(Locale.ROOT,
                        "%s vs %s on %s as player %d, %d games: %d wins, %d draws, %d losses (win rate %.2f)%s%n",
                        bot, opponent.cliName(), map.path(), seat.player(), games, record.wins(), record.draws(),
                        record.losses(), record.winRate(),
                        opponentCrashes > 0 ? "; " + opponentCrashes + " of the wins by the opponent's crash" : "");
            }
        } finally {
            bot.close();
        }
        System.out.println(timing(nanos));
        firstCalls.stream().mapToLong(Long::longValue).max().ifPresent(max -> System.out.printf(Locale.ROOT,
                "first getAction of each game, over %d games: max %.2f ms%n", firstCalls.size(), max / 1e6));
    }

    /** The bot of {@code checkpoint}, or why it cannot be read (missing, not a policy) as bad input. */
    private static JointPPOBot loadBot(UnitTypeTable utt, Path checkpoint, float temperature, StallBreak stall,
            Specialists specialists) {
        try {
            return new JointPPOBot(utt, checkpoint, temperature, stall, specialists);
        } catch (JointPpoException e) {
            throw new IllegalArgumentException("--checkpoint " + checkpoint + ": " + e.getMessage(), e);
        }
    }

    /** "player 0 Base 1, Worker 3, bank 6 | player 1 ...": each player's units by type, and resources. */
    static String census(GameState gs) {
        List<String> players = new ArrayList<>();
        for (int p = 0; p < 2; p++) {
            Map<String, Integer> units = new TreeMap<>();
            for (Unit u : gs.getPhysicalGameState().getUnits()) {
                if (u.getPlayer() == p) {
                    units.merge(u.getType().name, 1, Integer::sum);
                }
            }
            StringBuilder line = new StringBuilder("player " + p);
            units.forEach((type, n) -> line.append(' ').append(type).append(' ').append(n).append(','));
            players.add(line.append(" bank ").append(gs.getPlayer(p).getResources()).toString());
        }
        return String.join(" | ", players);
    }

    /** "getAction over N calls: p50 .. ms, p99 .. ms, max .. ms" (each game's first call left out). */
    static String timing(List<Long> nanos) {
        long[] sorted = nanos.stream().mapToLong(Long::longValue).sorted().toArray();
        if (sorted.length == 0) {
            return "getAction: no calls";
        }
        return String.format(Locale.ROOT, "getAction over %d calls: p50 %.2f ms, p99 %.2f ms, max %.2f ms",
                sorted.length, percentile(sorted, 0.50) / 1e6, percentile(sorted, 0.99) / 1e6,
                sorted[sorted.length - 1] / 1e6);
    }

    /** The nearest-rank percentile {@code q} of ascending {@code sorted}. */
    static long percentile(long[] sorted, double q) {
        int rank = (int) Math.ceil(q * sorted.length);
        return sorted[Math.max(0, Math.min(sorted.length, rank) - 1)];
    }
}
