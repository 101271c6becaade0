package jointppo;

import static org.junit.jupiter.api.Assertions.assertArrayEquals;
import static org.junit.jupiter.api.Assertions.assertEquals;
import static org.junit.jupiter.api.Assertions.assertFalse;
import static org.junit.jupiter.api.Assertions.assertThrows;
import static org.junit.jupiter.api.Assertions.assertTrue;

import java.nio.file.Files;
import java.nio.file.Path;
import java.util.Arrays;

import org.junit.jupiter.api.AfterEach;
import org.junit.jupiter.api.BeforeEach;
import org.junit.jupiter.api.Test;
import org.junit.jupiter.api.io.TempDir;

/** The bridge's contract: exceptions by kind of failure, and an agent that stays usable. */
class AgentTest {
    /** Two envs, observations of 3, two discrete heads of 3 and 2 choices; a rollout of 4 steps. */
    static final String CONFIG = """
            seed = 3
            total_timesteps = 64
            num_envs = 2
            num_steps = 4
            obs_dim = 3
            [action]
            kind = "discrete"
            heads = [3, 2]
            [ppo]
            num_minibatches = 2
            update_epochs = 1
            """;

    private Agent agent;

    @BeforeEach
    void create() {
        agent = Agent.create(CONFIG);
    }

    @AfterEach
    void close() {
        agent.close();
    }

    private static float[] obs() {
        return new float[] {0.1f, -0.2f, 0.3f, 1f, 0f, -1f};
    }

    private static boolean[] allLegal() {
        boolean[] m = new boolean[10];
        Arrays.fill(m, true);
        return m;
    }

    private void step() {
        agent.act(obs(), allLegal());
        agent.observe(new float[] {1f, 0f}, new boolean[2], new boolean[2], obs());
    }

    /** Observations of {@code rows} rows, each {@code [0.1 r, -0.2, 0.3]}. */
    private static float[] rowsOfObs(int rows) {
        float[] o = new float[rows * 3];
        for (int r = 0; r < rows; r++) {
            o[r * 3] = 0.1f * r;
            o[r * 3 + 1] = -0.2f;
            o[r * 3 + 2] = 0.3f;
        }
        return o;
    }

    private static boolean[] allLegal(int rows) {
        boolean[] m = new boolean[rows * 5];
        Arrays.fill(m, true);
        return m;
    }

    @Test
    void shapeComesFromTheConfig() {
        assertEquals(2, agent.numEnvs());
        assertEquals(3, agent.obsDim());
        assertEquals(2, agent.numSubActions());
        assertEquals(5, agent.maskLen());
    }

    @Test
    void sampledActionsRespectTheMasks() {
        boolean[] masks = new boolean[10];
        masks[2] = true; // env 0: head 0 may only take 2, head 1 only 1
        masks[4] = true;
        masks[5] = true; // env 1: head 0 only 0, head 1 only 0
        masks[8] = true;
        for (int i = 0; i < 20; i++) {
            Action a = agent.act(obs(), masks);
            assertArrayEquals(new float[] {2, 1, 0, 0}, a.actions());
            agent.observe(new float[2], new boolean[2], new boolean[2], obs());
        }
    }

    @Test
    void observeTrainsExactlyWhenARolloutIsFull() {
        // num_steps = 4: the 4th, 8th and 12th observe run an update, and only they.
        for (int i = 1; i <= 12; i++) {
            agent.act(obs(), allLegal());
            boolean updated = agent.observe(new float[] {1f, 0f}, new boolean[2], new boolean[2], obs());
            assertEquals(i % 4 == 0, updated, "observe " + i);
            Stats s = agent.stats();
            assertEquals(i / 4, s.updates(), "updates after observe " + i);
            assertEquals(2L * i, s.globalStep());
        }
    }

    @Test
    void statsReadTheUnclippedFractionsByLossKind() {
        assertTrue(agent.stats().unclippedByKind().isEmpty(), "before any update");
        for (int i = 0; i < 4; i++) {
            step();
        }
        Stats s = agent.stats();
        assertEquals(java.util.Set.of("compound", "sub-action", "mix-ratio", "mix-loss"), s.unclippedByKind().keySet());
        for (Stats.Unclipped u : s.unclippedByKind().values()) {
            assertTrue(u.sampleFrac() >= 0 && u.sampleFrac() <= 1, s.json());
            assertTrue(u.elementFrac() >= 0 && u.elementFrac() <= 1, s.json());
        }
    }

    /**
     * Rewards near Float.MAX_VALUE overflow the returns without reward scaling: the update is
     * refused, its rollout dropped, and the agent goes on (act next) and trains again.
     */
    @Test
    void aRefusedUpdateDropsItsRolloutAndTheAgentGoesOn() {
        for (String normReward : new String[] {"false", "true"}) {
            try (Agent a = Agent.create(CONFIG, "ppo.norm_reward=" + normReward)) {
                float[] huge = {3e38f, 3e38f};
                for (int i = 0; i < 3; i++) {
                    a.act(obs(), allLegal());
                    a.observe(huge, new boolean[2], new boolean[2], obs());
                }
                a.act(obs(), allLegal());
                if (normReward.equals("false")) {
                    var e = assertThrows(IllegalStateException.class,
                            () -> a.observe(huge, new boolean[2], new boolean[2], obs()));
                    assertTrue(e.getMessage().contains("rollout of 8 steps dropped"), e.getMessage());
                    assertTrue(e.getMessage().contains("set ppo.norm_reward = true"), e.getMessage());
                } else {
                    assertTrue(a.observe(huge, new boolean[2], new boolean[2], obs()), "scaled rewards train");
                }
                long updates = a.stats().updates();
                // 100 normal steps (50 of two environments): 12 more updates.
                for (int i = 0; i < 50; i++) {
                    a.act(obs(), allLegal());
                    a.observe(new float[] {1f, 0f}, new boolean[2], new boolean[2], obs());
                }
                assertEquals(updates + 12, a.stats().updates(), "norm_reward " + normReward);
            }
        }
    }

    /**
     * Behaviour cloning through the bridge: an expert's rule (head 0 takes 2 when the first
     * observation is positive, else 0; head 1 takes 1) learnt from its choices, the loss falling
     * and the greedy actions following the rule; illegal choices and a rollout in progress refused.
     */
    @Test
    void imitateLearnsAnExpertsChoices() {
        int rows = 64;
        java.util.Random rng = new java.util.Random(5);
        float[] o = new float[rows * 3];
        float[] expert = new float[rows * 2];
        for (int r = 0; r < rows; r++) {
            for (int j = 0; j < 3; j++) {
                o[r * 3 + j] = rng.nextFloat() * 2 - 1;
            }
            expert[r * 2] = o[r * 3] > 0 ? 2 : 0;
            expert[r * 2 + 1] = 1;
        }
        boolean[] legal = allLegal(rows);
        float first = agent.imitate(o, legal, expert, 1, 16);
        float last = agent.imitate(o, legal, expert, 300, 16);
        assertTrue(last < first * 0.5f, "loss " + first + " -> " + last);
        agent.setTraining(false);
        Action greedy = agent.actGreedy(o, legal);
        int agree = 0;
        for (int r = 0; r < rows; r++) {
            agree += greedy.choice(r, 0) == (int) expert[r * 2] && greedy.choice(r, 1) == 1 ? 1 : 0;
        }
        assertTrue(agree >= rows * 9 / 10, agree + " of " + rows + " rows follow the expert");
        boolean[] masked = legal.clone();
        masked[2] = false; // row 0 may not take 2 in head 0
        float[] illegal = expert.clone();
        illegal[0] = 2;
        var e = assertThrows(IllegalArgumentException.class, () -> agent.imitate(o, masked, illegal, 1, 16));
        assertTrue(e.getMessage().contains("row 0, head 0"), e.getMessage());
        agent.setTraining(true);
        agent.act(obs(), allLegal());
        var busy = assertThrows(IllegalStateException.class, () -> agent.imitate(o, legal, expert, 1, 16));
        assertTrue(busy.getMessage().contains("between rollouts"), busy.getMessage());
    }

    @Test
    void trainsAfterEveryRolloutAndCountsSteps() {
        for (int i = 0; i < 9; i++) {
            step();
        }
        Stats s = agent.stats();
        assertEquals(18, s.globalStep());
        assertEquals(2, s.updates());
        assertTrue(Double.isFinite(s.policyLoss()));
        assertTrue(s.json().contains("\"unclipped_by_kind\""));
    }

    @Test
    void badConfigIsAnIllegalArgumentNamingTheKey() {
        var e = assertThrows(IllegalArgumentException.class, () -> Agent.create(CONFIG, "ppo.gamma=1.5"));
        assertTrue(e.getMessage().contains("ppo.gamma"), e.getMessage());
        var syntax = assertThrows(IllegalArgumentException.class, () -> Agent.create("num_envs = ["));
        assertTrue(syntax.getMessage().contains("config"), syntax.getMessage());
        assertThrows(IllegalArgumentException.class, () -> Agent.create(null));
        assertThrows(IllegalArgumentException.class, () -> Agent.create(CONFIG, (String[]) null));
    }

    @Test
    void badArraysAreIllegalArgumentsAndLeaveTheAgentUsable() {
        assertThrows(IllegalArgumentException.class, () -> agent.act(null, allLegal()));
        assertThrows(IllegalArgumentException.class, () -> agent.act(obs(), null));
        assertThrows(IllegalArgumentException.class, () -> agent.act(new float[5], allLegal()));
        assertThrows(IllegalArgumentException.class, () -> agent.act(obs(), new boolean[9]));
        float[] nan = obs();
        nan[4] = Float.NaN;
        var e = assertThrows(IllegalArgumentException.class, () -> agent.act(nan, allLegal()));
        assertTrue(e.getMessage().contains("obs"), e.getMessage());
        assertThrows(IllegalArgumentException.class, () -> agent.actGreedy(new float[4], new boolean[5]));

        agent.act(obs(), allLegal());
        assertThrows(IllegalArgumentException.class, () -> agent.observe(null, new boolean[2], new boolean[2], obs()));
        assertThrows(IllegalArgumentException.class,
                () -> agent.observe(new float[] {Float.POSITIVE_INFINITY, 0}, new boolean[2], new boolean[2], obs()));
        assertThrows(IllegalArgumentException.class,
                () -> agent.observe(new float[2], new boolean[1], new boolean[2], obs()));
        assertThrows(IllegalArgumentException.class,
                () -> agent.observe(new float[2], new boolean[2], new boolean[2], obs(), null));
        agent.observe(new float[2], new boolean[2], new boolean[2], obs());
        step();
        assertEquals(4, agent.stats().globalStep());
    }

    @Test
    void callsOutOfOrderAreIllegalStates() {
        agent.act(obs(), allLegal());
        assertThrows(IllegalStateException.class, () -> agent.act(obs(), allLegal()));
        agent.observe(new float[2], new boolean[2], new boolean[2], obs());
        assertThrows(IllegalStateException.class,
                () -> agent.observe(new float[2], new boolean[2], new boolean[2], obs()));
        step();
    }

    @Test
    void aClosedAgentIsAnIllegalState() {
        Agent other = Agent.create(CONFIG);
        other.close();
        other.close(); // idempotent
        var e = assertThrows(IllegalStateException.class, () -> other.act(obs(), allLegal()));
        // The bridges' shared registry says "not live (already freed, ...)"; it used to say "closed".
        assertTrue(e.getMessage().contains("closed") || e.getMessage().contains("not live"), e.getMessage());
        assertThrows(IllegalStateException.class, other::stats);
        assertThrows(IllegalStateException.class, () -> other.save(Path.of("x.safetensors")));
        step(); // the other agents are untouched
    }

    /** The bridge's null check names the Java parameter, the core's checks the Rust one. */
    private static void assertNamesNextObs(IllegalArgumentException e) {
        assertTrue(e.getMessage().contains("next_obs") || e.getMessage().contains("nextObs"), e.getMessage());
    }

    @Test
    void observeNeedsTheNextObservations() {
        agent.act(obs(), allLegal());
        float[] r = new float[2];
        boolean[] f = new boolean[2];
        assertNamesNextObs(assertThrows(IllegalArgumentException.class, () -> agent.observe(r, f, f, null)));
        assertNamesNextObs(assertThrows(IllegalArgumentException.class, () -> agent.observe(r, f, f, null, obs())));
        var shortRows = assertThrows(IllegalArgumentException.class, () -> agent.observe(r, f, f, new float[5]));
        assertTrue(shortRows.getMessage().contains("next_obs"), shortRows.getMessage());
        var oneRow = assertThrows(IllegalArgumentException.class, () -> agent.observe(r, f, f, new float[3], obs()));
        assertTrue(oneRow.getMessage().contains("next_obs"), oneRow.getMessage());
        float[] nan = obs();
        nan[2] = Float.NaN;
        var e = assertThrows(IllegalArgumentException.class, () -> agent.observe(r, f, f, nan));
        assertTrue(e.getMessage().contains("next_obs"), e.getMessage());
        // The step still waits for its observe, and counts once.
        assertFalse(agent.observe(r, f, f, obs()));
        assertEquals(2, agent.stats().globalStep());
    }

    @Test
    void greedyActsOnAnyNumberOfRows() {
        Action one = agent.actGreedy(new float[] {0.5f, 0.5f, 0.5f}, new boolean[] {false, true, false, true, false});
        assertArrayEquals(new float[] {1, 0}, one.actions());
        assertEquals(1, one.values().length);
        Action three = agent.actGreedy(rowsOfObs(3), allLegal(3));
        assertEquals(6, three.actions().length);
        assertEquals(3, three.values().length);
        // Greedy acting records nothing: there is no step to observe.
        assertThrows(IllegalStateException.class, () -> agent.observe(new float[2], new boolean[2], new boolean[2], obs()));
    }

    @Test
    void outOfTrainingSamplingActsOnAnyNumberOfRows() {
        agent.setTraining(false);
        for (int rows : new int[] {1, 3}) {
            boolean[] masks = allLegal(rows);
            masks[0] = masks[1] = false; // row 0: head 0 may only take 2
            Action a = agent.act(rowsOfObs(rows), masks);
            assertEquals(rows * 2, a.actions().length);
            assertEquals(rows * 2, a.logp().length);
            assertEquals(rows, a.values().length);
            assertEquals(2, a.choice(0, 0));
            for (int r = 0; r < rows; r++) {
                assertTrue(a.choice(r, 0) >= 0 && a.choice(r, 0) < 3 && a.choice(r, 1) >= 0 && a.choice(r, 1) < 2);
                assertTrue(a.logp()[r * 2] <= 0 && Float.isFinite(a.values()[r]));
            }
        }
        assertEquals(0, agent.stats().globalStep(), "nothing recorded");
        agent.setTraining(true);
        step();
        assertEquals(2, agent.stats().globalStep());
    }

    @Test
    void aTrainingAgentSamplesItsNumEnvsRowsOnly() {
        for (int rows : new int[] {1, 3}) {
            var e = assertThrows(IllegalArgumentException.class, () -> agent.act(rowsOfObs(rows), allLegal(rows)));
            assertTrue(e.getMessage().contains("num_envs"), e.getMessage());
        }
        step(); // nothing was recorded: the agent acts and observes as usual
        assertEquals(2, agent.stats().globalStep());
    }

    @Test
    void saveAndLoadContinueTheSameRun(@TempDir Path dir) {
        step();
        Path ckpt = dir.resolve("agent.safetensors");
        agent.save(ckpt);
        try (Agent loaded = Agent.load(ckpt)) {
            assertEquals(agent.stats().globalStep(), loaded.stats().globalStep());
            Action a = agent.act(obs(), allLegal());
            Action b = loaded.act(obs(), allLegal());
            assertArrayEquals(a.actions(), b.actions());
            assertArrayEquals(a.logp(), b.logp());
        }
    }

    @Test
    void aCheckpointLoadsWithOtherHyperparametersButNotOtherShapes(@TempDir Path dir) {
        Path ckpt = dir.resolve("agent.safetensors");
        agent.save(ckpt);
        try (Agent loaded = Agent.load(ckpt, "ppo.learning_rate=0.001", "total_timesteps=5000")) {
            assertEquals(agent.numEnvs(), loaded.numEnvs());
        }
        var e = assertThrows(IllegalArgumentException.class, () -> Agent.load(ckpt, "num_envs=3"));
        assertTrue(e.getMessage().contains("num_envs"), e.getMessage());
    }

    /** A reward that depends on the actions, so that the updates have something to learn. */
    private static float[] rewards(Action a) {
        return new float[] {a.choice(0, 0) == 0 ? 1f : 0f, a.choice(1, 1) == 1 ? 0.5f : -0.5f};
    }

    @Test
    void aCheckpointBetweenActAndObserveResumesExactly(@TempDir Path dir) {
        for (int i = 0; i < 6; i++) { // into the second rollout
            step();
        }
        Action pending = agent.act(obs(), allLegal());
        Path ckpt = dir.resolve("mid-step.safetensors");
        agent.save(ckpt);
        try (Agent loaded = Agent.load(ckpt)) {
            assertEquals(agent.stats(), loaded.stats());
            // The loaded agent waits for the pending step's observe, as the saved one does.
            assertThrows(IllegalStateException.class, () -> loaded.act(obs(), allLegal()));
            boolean[] ended = {false, true};
            float[] rewards = rewards(pending);
            boolean a = agent.observe(rewards, ended, new boolean[2], obs());
            boolean b = loaded.observe(rewards, ended, new boolean[2], obs());
            assertFalse(a);
            assertEquals(a, b);
            // Through the end of that rollout (an update) and the whole next one.
            int updates = 0;
            for (int t = 0; t < 6; t++) {
                Action x = agent.act(obs(), allLegal());
                Action y = loaded.act(obs(), allLegal());
                assertArrayEquals(x.actions(), y.actions(), "step " + t);
                assertArrayEquals(x.logp(), y.logp(), "step " + t);
                assertArrayEquals(x.values(), y.values(), "step " + t);
                boolean[] truncated = {t % 3 == 2, false};
                boolean ux = agent.observe(rewards(x), new boolean[2], truncated, obs(), obs());
                boolean uy = loaded.observe(rewards(x), new boolean[2], truncated, obs(), obs());
                assertEquals(ux, uy, "step " + t);
                updates += ux ? 1 : 0;
            }
            assertEquals(2, updates);
            assertEquals(3, loaded.stats().updates());
            assertEquals(agent.stats().json(), loaded.stats().json());
        }
    }

    @Test
    void unreadableCheckpointsAreProjectExceptions(@TempDir Path dir) throws Exception {
        Path junk = dir.resolve("junk.safetensors");
        Files.writeString(junk, "not a checkpoint");
        assertThrows(JointPpoException.class, () -> Agent.load(junk));
        assertThrows(JointPpoException.class, () -> Agent.load(dir.resolve("missing.safetensors")));
    }

    /**
     * Output arrays of the wrong size are refused before the step is recorded: the agent does
     * not wait for an observe that the caller, who saw the call fail, will never send.
     */
    @Test
    void wrongOutputArraysAreRefusedBeforeTheStepIsRecorded() {
        long handle = agentHandle();
        IllegalArgumentException e = assertThrows(IllegalArgumentException.class,
                () -> Native.act(handle, obs(), allLegal(), false, new float[3], new float[4], new float[2]));
        assertTrue(e.getMessage().contains("`actions`: has 3 elements, expected 4"), e.getMessage());
        assertThrows(IllegalStateException.class,
                () -> agent.observe(new float[] {1f, 0f}, new boolean[2], new boolean[2], obs()),
                "nothing was recorded, so there is nothing to observe");
        step();
    }

    /** Configs that used to end the JVM (libgomp, a failed allocation) are exceptions now. */
    @Test
    void configsPastTheMachineAreIllegalArguments() {
        IllegalArgumentException threads = assertThrows(IllegalArgumentException.class,
                () -> Agent.create(CONFIG, "torch_threads=100000"));
        assertTrue(threads.getMessage().contains("`torch_threads`"), threads.getMessage());
        IllegalArgumentException memory = assertThrows(IllegalArgumentException.class,
                () -> Agent.create(CONFIG, "num_envs=1000000000", "total_timesteps=100000000000"));
        assertTrue(memory.getMessage().contains("memory limit"), memory.getMessage());
    }

    /** The native handle behind {@link #agent}, for calls below the public API. */
    private long agentHandle() {
        try {
            java.lang.reflect.Field f = Agent.class.getDeclaredField("handle");
            f.setAccessible(true);
            return f.getLong(agent);
        } catch (ReflectiveOperationException e) {
            throw new AssertionError(e);
        }
    }
}
