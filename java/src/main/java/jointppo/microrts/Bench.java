package jointppo.microrts;

import java.util.Arrays;
import java.util.Collections;
import java.util.Locale;
import java.util.Set;

import jointppo.Action;
import jointppo.Agent;

/**
 * Measures, on basesWorkers10x10 against one bot: the latency of the native {@code act} per game
 * tick (p50, p99) for a batch of envs, and env-steps/s of the loop with and without learning.
 */
public final class Bench {
    static final String USAGE = """
            usage: Bench [--envs 1,24] [--ticks 2000] [--opponent coacai] [--train-steps 50000]
              act latency: untrained agent, sampling, not recording; env-steps/s: --envs' last value""";

    private Bench() {}

    public static void main(String[] args) throws Exception {
        CommandLine.run(USAGE, () -> {
            CommandLine cl = new CommandLine(args, Set.of("envs", "ticks", "opponent", "train-steps"), Set.of());
            Opponent opponent = Opponent.parse(cl.get("opponent", "coacai"));
            int ticks = cl.getInt("ticks", 2000);
            int[] sizes = Arrays.stream(cl.get("envs", "1,24").split(",")).mapToInt(Integer::parseInt).toArray();
            for (int n : sizes) {
                latency(n, opponent, ticks);
            }
            int n = sizes[sizes.length - 1];
            throughput(n, opponent, ticks, false);
            throughput(n, opponent, cl.getInt("train-steps", 50_000) / n, true);
        });
    }

    private static MicroRtsVecEnv env(int n, Opponent opponent) {
        return new MicroRtsVecEnv(MicrortsHome.locate(), GameMap.BASES_WORKERS_10X10, Collections.nCopies(n, opponent), 2000);
    }

    private static Agent agent(int n) {
        var o = new java.util.ArrayList<>(AgentConfig.forMap(GameMap.BASES_WORKERS_10X10, n));
        o.add(AgentConfig.MLP);
        o.add("num_steps=256");
        return Agent.create(AgentConfig.paperPreset(), o.toArray(new String[0]));
    }

    private static void latency(int n, Opponent opponent, int ticks) {
        try (MicroRtsVecEnv env = env(n, opponent); Agent agent = agent(n)) {
            agent.setTraining(false);
            Step s = env.reset();
            long[] ns = new long[ticks];
            for (int t = -200; t < ticks; t++) {
                long t0 = System.nanoTime();
                Action a = agent.act(s.obs(), s.masks());
                if (t >= 0) {
                    ns[t] = System.nanoTime() - t0;
                }
                s = env.step(a);
            }
            Arrays.sort(ns);
            System.out.printf(Locale.ROOT, "act latency, %d envs: p50 %.3f ms, p99 %.3f ms (%d ticks)%n",
                    n, ns[ticks / 2] / 1e6, ns[(int) (ticks * 0.99)] / 1e6, ticks);
        }
    }

    private static void throughput(int n, Opponent opponent, int ticks, boolean learn) {
        try (MicroRtsVecEnv env = env(n, opponent); Agent agent = agent(n)) {
            agent.setTraining(learn);
            Step s = env.reset();
            long t0 = System.nanoTime();
            for (int t = 0; t < ticks; t++) {
                Action a = agent.act(s.obs(), s.masks());
                s = env.step(a);
                if (learn) {
                    agent.observe(s.rewards(), s.terminated(), s.truncated(), s.obs());
                }
            }
            double secs = (System.nanoTime() - t0) / 1e9;
            System.out.printf(Locale.ROOT, "%s, %d envs vs %s: %.0f env-steps/s (%d steps in %.1f s)%n",
                    learn ? "training (PPO updates included)" : "acting only (masked policy samples)",
                    n, opponent.cliName(), ticks * (double) n / secs, ticks * (long) n, secs);
        }
    }
}
