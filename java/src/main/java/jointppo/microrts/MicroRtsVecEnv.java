package jointppo.microrts;

import java.nio.file.Path;
import java.util.Arrays;
import java.util.Collections;
import java.util.List;

import ai.core.AI;
import ai.rewardfunction.AttackRewardFunction;
import ai.rewardfunction.ProduceBuildingRewardFunction;
import ai.rewardfunction.ProduceCombatUnitRewardFunction;
import ai.rewardfunction.ProduceWorkerRewardFunction;
import ai.rewardfunction.ResourceGatherRewardFunction;
import ai.rewardfunction.RewardFunctionInterface;
import ai.rewardfunction.WinLossRewardFunction;
import jointppo.Action;
import rts.units.UnitTypeTable;
import tests.JNIVecClient;

/**
 * Gym-microRTS 0.3.2's {@code MicroRTSVecEnv}, driven from Java through {@code tests.JNIVecClient}:
 * one step issues one unit's action in every env (the game advances once the last free unit
 * of a cycle has acted), the agent plays one seat of each env against a microRTS bot in the
 * other, and an env that ends (or reaches {@code maxSteps} steps) starts a new game at once.
 * Observations, masks and actions are as the env's {@link Seat} sees the board, laid out on one
 * {@link Canvas} for all envs: maps of several sizes train one gridnet together.
 */
public final class MicroRtsVecEnv implements AutoCloseable {
    /**
     * The rewards an env sums, in the order of the weights ({@code Train --reward-weights}):
     * Gym-μRTS's six, then ours, {@link BarracksRewardFunction} and {@link HitpointsLostRewardFunction}.
     */
    public static final List<String> REWARDS = List.of("WinLoss", "ResourceGather", "ProduceWorker",
            "ProduceBuilding", "Attack", "ProduceCombatUnit", "FirstBarracks", "HitpointsLost");
    /** How many of {@link #REWARDS} are Gym-μRTS's, the first ones. */
    private static final int GYM_MICRORTS_REWARDS = 6;
    /** Gym-μRTS's weights of its rewards, the paper's; ours weigh 0 unless asked for. */
    private static final double[] DEFAULT_REWARD_WEIGHTS = {10, 1, 1, 0.2, 1, 4, 0, 0};
    /** Sub-actions per step: source cell, then {@link ActionMasks#PARAMETER_HEADS}. */
    public static final int SUB_ACTIONS = 8;

    private final JNIVecClient client;
    private final List<GameMap> maps;
    private final Canvas canvas;
    private final int maxSteps;
    /** Each env's game ends, as a draw, at this many cycles (0: no limit); see {@link #cutAtCycles}. */
    private final int[] maxCycles;
    private final Seat[] seats;
    private final int[] players;
    private final double[] rewardWeights;
    /** Each env's raw {@link #REWARDS} summed over its current game. */
    private final double[][] gameRewards;

    /** The agent as player 0 of every env; see the general constructor. */
    public MicroRtsVecEnv(Path micrortsHome, GameMap map, List<Opponent> opponents, int maxSteps) {
        this(micrortsHome, map, opponents, Collections.nCopies(opponents.size(), Seat.PLAYER_0), maxSteps,
                defaultRewardWeights());
    }

    /**
     * {@code opponents.get(i)} plays env {@code i} against the agent in {@code seats.get(i)};
     * episodes are cut at {@code maxSteps} steps; a step's reward is {@link #REWARDS} weighted by
     * {@code rewardWeights}.
     */
    public MicroRtsVecEnv(Path micrortsHome, GameMap map, List<Opponent> opponents, List<Seat> seats, int maxSteps,
            double[] rewardWeights) {
        this(micrortsHome, Collections.nCopies(opponents.size(), map), opponents, seats, maxSteps, rewardWeights);
    }

    /**
     * As the constructor above, env {@code i} playing {@code maps.get(i)}, on the smallest canvas
     * that holds them all ({@link Canvas#of(List)}).
     */
    public MicroRtsVecEnv(Path micrortsHome, List<GameMap> maps, List<Opponent> opponents, List<Seat> seats,
            int maxSteps, double[] rewardWeights) {
        this(micrortsHome, maps, Canvas.of(maps), opponents, seats, maxSteps, rewardWeights);
    }

    /**
     * As the constructor above, on {@code canvas}, which must hold every map: a sampler of an
     * asynchronous run plays some of the run's maps on the canvas of them all.
     */
    public MicroRtsVecEnv(Path micrortsHome, List<GameMap> maps, Canvas canvas, List<Opponent> opponents,
            List<Seat> seats, int maxSteps, double[] rewardWeights) {
        if (opponents.isEmpty() || maxSteps < 1 || seats.size() != opponents.size()
                || maps.size() != opponents.size()) {
            throw new IllegalArgumentException("need at least one env, a seat and a map per env and maxSteps >= 1");
        }
        for (GameMap m : maps) {
            canvas.checkFits("map " + m.name(), m.height(), m.width());
        }
        GameMap map = maps.get(0);
        this.rewardWeights = checkedRewardWeights(rewardWeights);
        this.maps = List.copyOf(maps);
        this.canvas = canvas;
        this.maxSteps = maxSteps;
        this.seats = seats.toArray(new Seat[0]);
        this.players = seats.stream().mapToInt(Seat::player).toArray();
        this.gameRewards = new double[seats.size()][REWARDS.size()];
        this.maxCycles = new int[seats.size()];
        UnitTypeTable utt = new UnitTypeTable();
        RewardFunctionInterface[] rewards = {
            new WinLossRewardFunction(), new ResourceGatherRewardFunction(),
            new ProduceWorkerRewardFunction(), new ProduceBuildingRewardFunction(),
            new AttackRewardFunction(), new ProduceCombatUnitRewardFunction(),
            new BarracksRewardFunction(), new HitpointsLostRewardFunction(),
        };
        AI[] bots = opponents.stream().map(o -> o.create(utt)).toArray(AI[]::new);
        try {
            client = new JNIVecClient(opponents.size(), maxSteps, rewards, micrortsHome.toString(),
                    map.path(), bots, utt);
        } catch (Exception e) {
            throw new IllegalStateException("cannot start microRTS on " + map.path() + ": " + e, e);
        }
        for (int i = 0; i < maps.size(); i++) {
            if (!maps.get(i).equals(map)) {
                playOn(client.clients[i], micrortsHome.resolve(maps.get(i).path()));
            }
        }
    }

    /**
     * Makes {@code env} start its games (from its next reset on) on the map in {@code file}:
     * {@code JNIVecClient} takes one map for all its envs, and each env reloads its map from
     * its {@code mapPath} at every reset, so that is set.
     */
    private static void playOn(tests.JNIClient env, Path file) {
        try {
            java.lang.reflect.Field mapPath = tests.JNIClient.class.getDeclaredField("mapPath");
            mapPath.setAccessible(true);
            mapPath.set(env, file.toString());
        } catch (ReflectiveOperationException e) {
            throw new IllegalStateException("this microrts.jar's JNIClient has no mapPath to set: " + e, e);
        }
    }

    /**
     * Ends each env's games, as draws cut off (truncated), once they reach {@code limit} of the
     * env's map in game cycles, as a tournament ends a game at its cycle limit
     * ({@link GameMap#competitionCycles}); the step limit still applies. Returns this env.
     */
    public MicroRtsVecEnv cutAtCycles(java.util.function.ToIntFunction<GameMap> limit) {
        for (int i = 0; i < maxCycles.length; i++) {
            maxCycles[i] = limit.applyAsInt(maps.get(i));
            if (maxCycles[i] < 1) {
                throw new IllegalArgumentException("a cycle limit must be at least 1, not " + maxCycles[i]
                        + " (map " + maps.get(i).name() + ")");
            }
        }
        return this;
    }

    /** The cycle env {@code i}'s game is at (the engine keeps its state in a field it does not expose). */
    private int cycle(int i) {
        try {
            return ((rts.GameState) JNI_CLIENT_GAME.get(client.clients[i])).getTime();
        } catch (IllegalAccessException e) {
            throw new IllegalStateException("cannot read the game of env " + i + ": " + e, e);
        }
    }

    private static final java.lang.reflect.Field JNI_CLIENT_GAME = jniClientGame();

    private static java.lang.reflect.Field jniClientGame() {
        try {
            java.lang.reflect.Field gs = tests.JNIClient.class.getDeclaredField("gs");
            gs.setAccessible(true);
            return gs;
        } catch (ReflectiveOperationException e) {
            throw new IllegalStateException("this microrts.jar's JNIClient has no game state gs: " + e, e);
        }
    }

    /**
     * Starts a new game in each env of {@code r} whose game reached its cycle limit undecided,
     * as {@code JNIVecClient} does at its step limit (the new game's observation in {@code r},
     * done set); returns which.
     */
    private boolean[] cutAtCycleLimits(JNIVecClient.Responses r) {
        boolean[] cut = new boolean[numEnvs()];
        for (int i = 0; i < cut.length; i++) {
            if (maxCycles[i] > 0 && !r.done[i][0] && cycle(i) >= maxCycles[i]) {
                final int env = i;
                r.observation[i] = engine(() -> client.clients[env].reset(players[env])).observation;
                r.done[i][0] = true;
                client.envSteps[i] = 0;
                cut[i] = true;
            }
        }
        return cut;
    }

    /** A copy of Gym-μRTS's reward weights, {@code {10, 1, 1, 0.2, 1, 4}}, and 0 for each of ours. */
    public static double[] defaultRewardWeights() {
        return DEFAULT_REWARD_WEIGHTS.clone();
    }

    /**
     * {@code weights}, copied, once they are finite numbers for the first {@link #REWARDS}: at
     * least Gym-μRTS's six (as Gym-μRTS takes them), at most one for each; those not given weigh 0.
     */
    static double[] checkedRewardWeights(double[] weights) {
        if (weights == null || weights.length < GYM_MICRORTS_REWARDS || weights.length > REWARDS.size()
                || !Arrays.stream(weights).allMatch(Double::isFinite)) {
            throw new IllegalArgumentException("reward weights must be " + rewardWeightsForm() + "; got "
                    + Arrays.toString(weights));
        }
        return Arrays.copyOf(weights, REWARDS.size());
    }

    /** What {@link #checkedRewardWeights} accepts, in words, for the messages that refuse the rest. */
    static String rewardWeightsForm() {
        return GYM_MICRORTS_REWARDS + " to " + REWARDS.size() + " finite numbers, for "
                + String.join(", ", REWARDS) + " in this order (those left off weigh 0)";
    }

    public int numEnvs() {
        return players.length;
    }

    /** Values per env's observation, on the canvas. */
    public int obsDim() {
        return canvas.obsDim();
    }

    /** Entries per env's mask, on the canvas. */
    public int maskLen() {
        return canvas.maskLen();
    }

    /** Starts a new game in every env. */
    public Step reset() {
        JNIVecClient.Responses r = engine(() -> client.reset(players));
        int n = numEnvs();
        for (double[] game : gameRewards) {
            Arrays.fill(game, 0);
        }
        return step(r, new float[n], new boolean[n], new boolean[n], new GameOutcome[n], new double[n][]);
    }

    /** The agent's seat in env {@code i}. */
    public Seat seat(int i) {
        return seats[i];
    }

    /** The map env {@code i} plays. */
    public GameMap map(int i) {
        return maps.get(i);
    }

    /** Issues the agent's actions ({@code [numEnvs * 8]}, see {@link Action}). */
    public Step step(Action action) {
        int[][] actions = new int[numEnvs()][SUB_ACTIONS];
        for (int i = 0; i < actions.length; i++) {
            for (int k = 0; k < SUB_ACTIONS; k++) {
                actions[i][k] = action.choice(i, k);
            }
        }
        return step(actions);
    }

    /**
     * Issues one {@code int[8]} action per env, each as its env's seat sees the board (its source
     * cell a cell of the canvas, within the env's map).
     */
    public Step step(int[][] seen) {
        int n = numEnvs();
        int[][] actions = new int[n][];
        for (int i = 0; i < n; i++) {
            GameMap map = maps.get(i);
            actions[i] = seen[i].clone();
            actions[i][0] = canvas.own(actions[i][0], map.height(), map.width());
            seats[i].turnAction(actions[i], map.cells());
        }
        int[] stepsBefore = client.envSteps.clone();
        JNIVecClient.Responses r = engine(() -> client.step(actions, players));
        boolean[] cut = cutAtCycleLimits(r);
        float[] rewards = new float[n];
        boolean[] terminated = new boolean[n];
        boolean[] truncated = new boolean[n];
        GameOutcome[] outcomes = new GameOutcome[n];
        double[][] finished = new double[n][];
        for (int i = 0; i < n; i++) {
            double[] raw = r.reward[i];
            double weighted = 0;
            for (int j = 0; j < rewardWeights.length; j++) {
                weighted += rewardWeights[j] * raw[j];
                gameRewards[i][j] += raw[j];
            }
            rewards[i] = (float) weighted;
            if (r.done[i][0]) {
                outcomes[i] = GameOutcome.fromWinLossReward(raw[0]);
                // JNIVecClient reports its step limit as done too; undecided there means cut off.
                truncated[i] = outcomes[i] == GameOutcome.DRAW && (stepsBefore[i] + 1 >= maxSteps || cut[i]);
                terminated[i] = !truncated[i];
                finished[i] = gameRewards[i].clone();
                Arrays.fill(gameRewards[i], 0);
            }
        }
        return step(r, rewards, terminated, truncated, outcomes, finished);
    }

    private Step step(JNIVecClient.Responses r, float[] rewards, boolean[] terminated,
            boolean[] truncated, GameOutcome[] outcomes, double[][] finished) {
        int n = numEnvs();
        float[] obs = new float[n * obsDim()];
        for (int i = 0; i < n; i++) {
            ObservationEncoder.encode(r.observation[i], seats[i], canvas, obs, i * obsDim());
        }
        return new Step(obs, masks(), rewards, terminated, truncated, outcomes, finished);
    }

    /**
     * Every env's autoregressive mask, from the engine's free units and their valid actions (each
     * env's location mask, {@code ai1UnitMasks}, of its own map's size).
     */
    private boolean[] masks() {
        boolean[] out = new boolean[numEnvs() * maskLen()];
        for (int i = 0; i < numEnvs(); i++) {
            GameMap map = maps.get(i);
            int[] cells = ActionMasks.freeCells(client.clients[i].ai1UnitMasks);
            int[][] units = new int[cells.length][];
            for (int k = 0; k < cells.length; k++) {
                units[k] = new int[] {cells[k]};
            }
            final int env = i;
            int[][] unitMasks = cells.length == 0 ? new int[0][]
                    : engine(() -> client.clients[env].getUnitActionMasks(units));
            ActionMasks.write(out, i * maskLen(), canvas, map.height(), map.width(), cells, unitMasks, seats[i]);
        }
        return out;
    }

    private interface EngineCall<T> {
        T call() throws Exception;
    }

    /** The engine declares {@code throws Exception} everywhere; its failures are bugs or setup. */
    private static <T> T engine(EngineCall<T> call) {
        try {
            return call.call();
        } catch (RuntimeException e) {
            throw e;
        } catch (Exception e) {
            throw new IllegalStateException("microRTS failed: " + e, e);
        }
    }

    @Override
    public void close() {
        engine(() -> {
            client.close();
            return null;
        });
    }
}
