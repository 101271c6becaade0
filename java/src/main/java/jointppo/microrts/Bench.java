package jointppo.microrts;

import java.util.Arrays;
import java.util.Collections;
import java.util.Locale;
import java.util.Random;
import java.util.Set;

import jointppo.Action;
import jointppo.Agent;

/**
 * Measures, on a map (basesWorkers10x10 by default) against one bot: the latency of the native
 * {@code act} per game tick (p50, p99) for a batch of envs, and env-steps/s of the loop with
 * random legal actions and no network (the engine's own rate: the limit), acting with the
 * network, and training it.
 */
public final class Bench {
    static final String USAGE = """
            usage: Bench [--envs 1,24] [--ticks 2000] [--opponent coacai] [--train-steps 50000]
                         [--map 10x10] [--network mlp|cnn|gridnet]
              act latency: untrained agent, sampling, not recording; env-steps/s: --envs' last value;
              --network: the 256-256 MLP of the committed 10x10 model (default), the paper's CNN, or
              the gridnet (half Gym-muRTS's width, the size-free fallback's)""";

    private Bench() {}

    public static void main(String[] args) throws Exception {
        CommandLine.run(USAGE, () -> {
            CommandLine cl = new CommandLine(args, Set.of("envs", "ticks", "opponent", "train-steps", "map",
                    "network"), Set.of());
            Opponent opponent = Opponent.parse(cl.get("opponent", "coacai"));
            GameMap map = GameMap.parse(cl.get("map", "10x10"));
            String network = cl.get("network", "mlp");
            int ticks = cl.getInt("ticks", 2000);
            int[] sizes = Arrays.stream(cl.get("envs", "1,24").split(",")).mapToInt(Integer::parseInt).toArray();
            Setup setup = new Setup(map, network, opponent);
            for (int n : sizes) {
                latency(setup, n, ticks);
            }
            int n = sizes[sizes.length - 1];
            throughput(setup, n, ticks, Mode.RANDOM);
            throughput(setup, n, ticks, Mode.ACT);
            throughput(setup, n, cl.getInt("train-steps", 50_000) / n, Mode.TRAIN);
        });
    }

    /** What is measured: the map, the network, the opponent. */
    private record Setup(GameMap map, String network, Opponent opponent) {
        MicroRtsVecEnv env(int n) {
            return new MicroRtsVecEnv(MicrortsHome.locate(), map, Collections.nCopies(n, opponent), 2000);
        }

        Agent agent(int n) {
            var o = new java.util.ArrayList<>(AgentConfig.forMap(Canvas.of(map), n));
            switch (network) {
                case "mlp" -> o.add(AgentConfig.MLP);
                case "cnn" -> { }
                case "gridnet" -> {
                    o.addAll(AgentConfig.gridnet(Canvas.of(map)));
                    o.add("network.channels=[16, 32, 64, 128]");
                }
                default -> throw new IllegalArgumentException("--network takes mlp, cnn or gridnet, got " + network);
            }
            o.add("num_steps=256");
            return Agent.create(AgentConfig.paperPreset(), o.toArray(new String[0]));
        }
    }

    /** How a throughput run chooses its actions. */
    private enum Mode {
        RANDOM("random legal actions, no network (the engine's rate)"),
        ACT("acting only (masked policy samples)"),
        TRAIN("training (PPO updates included)");

        final String label;

        Mode(String label) {
            this.label = label;
        }
    }

    private static void latency(Setup setup, int n, int ticks) {
        try (MicroRtsVecEnv env = setup.env(n); Agent agent = setup.agent(n)) {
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
            System.out.printf(Locale.ROOT, "act latency, %d envs, %s on %s: p50 %.3f ms, p99 %.3f ms (%d ticks)%n",
                    n, setup.network(), setup.map().name(), ns[ticks / 2] / 1e6, ns[(int) (ticks * 0.99)] / 1e6,
                    ticks);
        }
    }

    private static void throughput(Setup setup, int n, int ticks, Mode mode) {
        try (MicroRtsVecEnv env = setup.env(n); Agent agent = setup.agent(n)) {
            agent.setTraining(mode == Mode.TRAIN);
            Random rng = new Random(1);
            int cells = setup.map().cells();
            Step s = env.reset();
            long t0 = System.nanoTime();
            for (int t = 0; t < ticks; t++) {
                Action a = mode == Mode.RANDOM ? randomLegal(s.masks(), n, cells, rng) : agent.act(s.obs(), s.masks());
                s = env.step(a);
                if (mode == Mode.TRAIN) {
                    agent.observe(s.rewards(), s.terminated(), s.truncated(), s.obs());
                }
            }
            double secs = (System.nanoTime() - t0) / 1e9;
            System.out.printf(Locale.ROOT, "%s, %d envs vs %s, %s on %s: %.0f env-steps/s (%d steps in %.1f s)%n",
                    mode.label, n, setup.opponent().cliName(), setup.network(), setup.map().name(),
                    ticks * (double) n / secs, ticks * (long) n, secs);
        }
    }

    /**
     * Uniformly random legal actions in the autoregressive layout the agent sees: a legal cell
     * (its unit acts), then a legal entry of each of that cell's heads.
     */
    static Action randomLegal(boolean[] masks, int n, int cells, Random rng) {
        int[] heads = ActionMasks.PARAMETER_HEADS;
        int perRow = ActionMasks.size(cells);
        float[] actions = new float[n * (heads.length + 1)];
        for (int r = 0; r < n; r++) {
            int row = r * perRow;
            int cell = pick(masks, row, cells, rng);
            actions[r * (heads.length + 1)] = cell;
            int at = row + cells + cell * ActionMasks.UNIT_MASK;
            for (int h = 0; h < heads.length; h++) {
                actions[r * (heads.length + 1) + h + 1] = pick(masks, at, heads[h], rng);
                at += heads[h];
            }
        }
        return new Action(actions, new float[0], new float[0], heads.length + 1);
    }

    /** A random index of the true entries of {@code masks[from, from + len)}, 0 where none is. */
    private static int pick(boolean[] masks, int from, int len, Random rng) {
        int legal = 0;
        for (int i = 0; i < len; i++) {
            legal += masks[from + i] ? 1 : 0;
        }
        if (legal == 0) {
            return 0;
        }
        int k = rng.nextInt(legal);
        for (int i = 0; i < len; i++) {
            if (masks[from + i] && k-- == 0) {
                return i;
            }
        }
        throw new AssertionError("counted above");
    }
}
