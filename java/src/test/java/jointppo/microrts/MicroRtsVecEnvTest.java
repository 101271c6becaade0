package jointppo.microrts;

import static org.junit.jupiter.api.Assertions.assertArrayEquals;
import static org.junit.jupiter.api.Assertions.assertEquals;
import static org.junit.jupiter.api.Assertions.assertFalse;
import static org.junit.jupiter.api.Assertions.assertNull;
import static org.junit.jupiter.api.Assertions.assertThrows;
import static org.junit.jupiter.api.Assertions.assertTrue;

import java.nio.file.Path;
import java.util.Collections;
import java.util.List;

import org.junit.jupiter.api.Test;
import org.junit.jupiter.api.io.TempDir;

import jointppo.Action;
import jointppo.Agent;
import rts.PhysicalGameState;
import rts.units.Unit;
import rts.units.UnitTypeTable;

/** The environment against the engine: observation planes, masks, rewards and episode ends. */
class MicroRtsVecEnvTest {
    private static final GameMap MAP = GameMap.BASES_WORKERS_10X10;
    private static final int CELLS = MAP.cells();
    private static final int HW = CELLS;

    private static MicroRtsVecEnv env(int n, Opponent opponent, int maxSteps) {
        return new MicroRtsVecEnv(MicrortsHome.locate(), MAP, Collections.nCopies(n, opponent), maxSteps);
    }

    private static int hot(float[] obs, int group, int cell) {
        int base = 0;
        for (int g = 0; g < group; g++) {
            base += ObservationEncoder.PLANE_SIZES[g];
        }
        int found = -1;
        for (int v = 0; v < ObservationEncoder.PLANE_SIZES[group]; v++) {
            if (obs[(base + v) * HW + cell] == 1f) {
                assertEquals(-1, found, "two hot entries in group " + group + " at cell " + cell);
                found = v;
            }
        }
        return found;
    }

    @Test
    void observationIsTheEnginesStateOneHotChannelMajor() throws Exception {
        UnitTypeTable utt = new UnitTypeTable();
        PhysicalGameState pgs = PhysicalGameState.load(MicrortsHome.locate().resolve(MAP.path()).toString(), utt);
        try (MicroRtsVecEnv env = env(1, Opponent.PASSIVE, 100)) {
            float[] obs = env.reset().obs();
            assertEquals(27 * CELLS, obs.length);
            for (int cell = 0; cell < CELLS; cell++) {
                Unit u = pgs.getUnitAt(cell % 10, cell / 10);
                int[] expected = u == null ? new int[] {0, 0, 0, 0, 0}
                        : new int[] {Math.min(u.getHitPoints(), 4), Math.min(u.getResources(), 4),
                            u.getPlayer() < 0 ? 0 : u.getPlayer() + 1, u.getType().ID + 1, 0};
                for (int g = 0; g < 5; g++) {
                    assertEquals(expected[g], hot(obs, g, cell), "group " + g + " at cell " + cell);
                }
            }
            // Spot checks against the map file: our worker at (1,1), the enemy base at (7,8).
            assertEquals(4, hot(obs, 3, 11)); // worker: type id 3, +1 for "none"
            assertEquals(1, hot(obs, 2, 11)); // ours
            assertEquals(2, hot(obs, 2, 87)); // theirs
            assertEquals(4, hot(obs, 1, 0)); // 20 resources, clipped to the plane count
        }
    }

    @Test
    void masksOfTheStartingPosition() {
        try (MicroRtsVecEnv env = env(1, Opponent.PASSIVE, 100)) {
            boolean[] m = env.reset().masks();
            assertEquals(CELLS * 79, m.length);
            for (int cell = 0; cell < CELLS; cell++) {
                assertEquals(cell == 11 || cell == 12, m[cell], "location mask at " + cell);
            }
            boolean[] worker = unitMask(m, 11);
            boolean[] base = unitMask(m, 12);
            // Worker at (1,1): up, down, left free; right is our base.
            assertArrayEquals(new boolean[] {true, false, true, true}, slice(worker, 6, 4));
            assertTrue(worker[1], "the worker can move");
            assertFalse(worker[2], "no resource next to the worker");
            assertTrue(worker[4], "5 resources: the worker can build barracks");
            assertTrue(slice(worker, 22, 7)[2], "barracks (type id 2)");
            // Base at (2,1): it cannot move; it can produce a worker (type id 3).
            assertFalse(base[1]);
            assertTrue(base[4]);
            assertTrue(slice(base, 22, 7)[3]);
            for (int cell = 0; cell < CELLS; cell++) {
                if (cell != 11 && cell != 12) {
                    assertArrayEquals(new boolean[78], unitMask(m, cell), "no unit at " + cell);
                }
            }
        }
    }

    /**
     * Maps of one size dealt to the envs: each env plays its own (FourBasesWorkers8x8 starts with
     * more free units than basesWorkers8x8A), and every env reloads its map when its game ends.
     */
    @Test
    void eachEnvPlaysTheMapDealtToIt() {
        GameMap a = GameMap.parse("basesWorkers8x8A");
        GameMap four = GameMap.parse("FourBasesWorkers8x8");
        List<Opponent> opponents = List.of(Opponent.PASSIVE, Opponent.PASSIVE);
        try (MicroRtsVecEnv env = new MicroRtsVecEnv(MicrortsHome.locate(), List.of(a, four), opponents,
                List.of(Seat.PLAYER_0, Seat.PLAYER_0), 5, MicroRtsVecEnv.defaultRewardWeights())) {
            for (int game = 0; game < 2; game++) {
                Step s = game == 0 ? env.reset() : null;
                for (int t = 0; s == null || t < 6; t++) {
                    s = env.step(new int[2][MicroRtsVecEnv.SUB_ACTIONS]);
                }
                int ml = env.maskLen();
                int[] free = new int[2];
                for (int i = 0; i < 2; i++) {
                    for (int c = 0; c < a.cells(); c++) {
                        free[i] += s.masks()[i * ml + c] ? 1 : 0;
                    }
                }
                assertTrue(free[1] > free[0], "game " + game + ": free units " + free[0] + " and " + free[1]);
            }
        }
    }

    /**
     * Maps of several sizes (8x8 from both seats, 16x16 from seat 1, a 7x11 map written here) on
     * one 16x16 canvas: each env's observation and masks are those of its map alone, at the
     * canvas's top-left corner, zero and false elsewhere, through several hundred steps of legal
     * actions (and the games that restart on the way).
     */
    @Test
    void mapsOfSeveralSizesSitOnOneCanvas(@TempDir Path dir) throws Exception {
        GameMap unseen = GameMap.of(MicrortsHome.locate(), AnyMapTest.unseenMap(dir));
        List<GameMap> maps = List.of(GameMap.BASES_WORKERS_8X8, GameMap.BASES_WORKERS_8X8,
                GameMap.BASES_WORKERS_16X16, unseen);
        List<Seat> seats = List.of(Seat.PLAYER_0, Seat.PLAYER_1, Seat.PLAYER_1, Seat.PLAYER_0);
        Canvas canvas = new Canvas(16, 16);
        int n = maps.size();
        try (MicroRtsVecEnv env = new MicroRtsVecEnv(MicrortsHome.locate(), maps,
                Collections.nCopies(n, Opponent.RANDOM_BIASED), seats, 150, MicroRtsVecEnv.defaultRewardWeights())) {
            assertEquals(canvas.obsDim(), env.obsDim());
            assertEquals(canvas.maskLen(), env.maskLen());
            Step s = env.reset();
            // At the start each env sees what an env of its map alone sees, moved to the corner.
            for (int i = 0; i < n; i++) {
                GameMap map = maps.get(i);
                try (MicroRtsVecEnv alone = new MicroRtsVecEnv(MicrortsHome.locate(), map, List.of(Opponent.PASSIVE),
                        List.of(seats.get(i)), 150, MicroRtsVecEnv.defaultRewardWeights())) {
                    Step own = alone.reset();
                    assertArrayEquals(onCanvas(own.obs(), map, canvas), slice(s.obs(), i * env.obsDim(), env.obsDim()),
                            "env " + i + "'s observation");
                    assertArrayEquals(onCanvas(own.masks(), map, canvas),
                            slice(s.masks(), i * env.maskLen(), env.maskLen()), "env " + i + "'s masks");
                }
            }
            java.util.Random rng = new java.util.Random(1);
            int games = 0;
            int acted = 0;
            for (int t = 0; t < 400; t++) {
                for (int i = 0; i < n; i++) {
                    assertOnlyItsMap(s, env, i, maps.get(i), canvas, "step " + t + ", env " + i);
                }
                Action a = Bench.randomLegal(s.masks(), n, canvas.cells(), rng);
                for (int i = 0; i < n; i++) {
                    acted += s.masks()[i * env.maskLen() + a.choice(i, 0)] ? 1 : 0;
                }
                s = env.step(a);
                for (GameOutcome o : s.outcomes()) {
                    games += o == null ? 0 : 1;
                }
            }
            assertTrue(games >= n, "every env's game ended at least once: " + games);
            assertTrue(acted > 400, "units acted " + acted + " times");
        }
        IllegalArgumentException e = assertThrows(IllegalArgumentException.class,
                () -> new MicroRtsVecEnv(MicrortsHome.locate(), List.of(GameMap.BASES_WORKERS_10X10), new Canvas(8, 12),
                        List.of(Opponent.PASSIVE), List.of(Seat.PLAYER_0), 5, MicroRtsVecEnv.defaultRewardWeights()));
        assertTrue(e.getMessage().contains("map 10x10 (10x10) does not fit on the 12x8 canvas"), e.getMessage());
    }

    /**
     * A cycle limit ends an undecided game as a draw cut off (truncated, not terminated) at that
     * game cycle, and the env plays on in a new game; the step limit still applies.
     */
    @Test
    void aCycleLimitCutsUndecidedGamesAsDraws() throws Exception {
        int n = 2;
        try (MicroRtsVecEnv env = new MicroRtsVecEnv(MicrortsHome.locate(), GameMap.BASES_WORKERS_8X8,
                Collections.nCopies(n, Opponent.PASSIVE), List.of(Seat.PLAYER_0, Seat.PLAYER_1), 100_000,
                MicroRtsVecEnv.defaultRewardWeights()).cutAtCycles(map -> 40)) {
            Step s = env.reset();
            java.util.Random rng = new java.util.Random(3);
            int cut = 0;
            for (int t = 0; t < 3000 && cut < 2 * n; t++) {
                s = env.step(Bench.randomLegal(s.masks(), n, GameMap.BASES_WORKERS_8X8.cells(), rng));
                for (int i = 0; i < n; i++) {
                    if (s.outcomes()[i] != null) {
                        assertEquals(GameOutcome.DRAW, s.outcomes()[i], "env " + i + " at step " + t);
                        assertTrue(s.truncated()[i] && !s.terminated()[i], "env " + i + ": cut off, not over");
                        cut++;
                    }
                }
            }
            assertEquals(2 * n, cut, "each env's first two games were cut at 40 cycles");
        }
        try (MicroRtsVecEnv env = new MicroRtsVecEnv(MicrortsHome.locate(), GameMap.BASES_WORKERS_8X8,
                List.of(Opponent.PASSIVE), List.of(Seat.PLAYER_0), 5, MicroRtsVecEnv.defaultRewardWeights())) {
            IllegalArgumentException e = assertThrows(IllegalArgumentException.class, () -> env.cutAtCycles(map -> 0));
            assertTrue(e.getMessage().contains("a cycle limit must be at least 1"), e.getMessage());
        }
    }

    /** Env {@code i}'s cells of its own map each hold one entry of every one-hot group; the rest are zero and false. */
    private static void assertOnlyItsMap(Step s, MicroRtsVecEnv env, int i, GameMap map, Canvas canvas, String what) {
        int cells = canvas.cells();
        for (int c = 0; c < cells; c++) {
            boolean inMap = c / canvas.width() < map.height() && c % canvas.width() < map.width();
            int ones = 0;
            for (int ch = 0; ch < ObservationEncoder.CHANNELS; ch++) {
                ones += s.obs()[i * env.obsDim() + ch * cells + c] == 1f ? 1 : 0;
            }
            assertEquals(inMap ? ObservationEncoder.PLANE_SIZES.length : 0, ones, what + ": canvas cell " + c);
            if (!inMap) {
                int at = i * env.maskLen();
                assertFalse(s.masks()[at + c], what + ": location mask at padding " + c);
                for (int j = 0; j < ActionMasks.UNIT_MASK; j++) {
                    assertFalse(s.masks()[at + cells + c * ActionMasks.UNIT_MASK + j], what + ": unit mask at " + c);
                }
            }
        }
    }

    /** An observation of {@code map} alone, laid out on {@code canvas}. */
    private static float[] onCanvas(float[] own, GameMap map, Canvas canvas) {
        float[] out = new float[canvas.obsDim()];
        for (int ch = 0; ch < ObservationEncoder.CHANNELS; ch++) {
            for (int c = 0; c < map.cells(); c++) {
                out[ch * canvas.cells() + canvas.place(c, map.width())] = own[ch * map.cells() + c];
            }
        }
        return out;
    }

    /** The masks of {@code map} alone, laid out on {@code canvas}. */
    private static boolean[] onCanvas(boolean[] own, GameMap map, Canvas canvas) {
        boolean[] out = new boolean[canvas.maskLen()];
        for (int c = 0; c < map.cells(); c++) {
            int at = canvas.place(c, map.width());
            out[at] = own[c];
            System.arraycopy(own, map.cells() + c * ActionMasks.UNIT_MASK, out, canvas.cells() + at * ActionMasks.UNIT_MASK,
                    ActionMasks.UNIT_MASK);
        }
        return out;
    }

    @Test
    void theSixteenBySixteenMapHasItsOwnSizes() {
        GameMap big = GameMap.BASES_WORKERS_16X16;
        try (MicroRtsVecEnv env = new MicroRtsVecEnv(MicrortsHome.locate(), big, List.of(Opponent.COACAI), 100);
                Agent agent = TestAgents.untrained(big, 1)) {
            Step s = env.reset();
            assertEquals(27 * 256, s.obs().length);
            assertEquals(256 * 79, s.masks().length);
            // Our worker at (1,1) and base at (2,2): cells 17 and 34.
            for (int cell = 0; cell < 256; cell++) {
                assertEquals(cell == 17 || cell == 34, s.masks()[cell], "location mask at " + cell);
            }
            agent.setTraining(false);
            for (int t = 0; t < 50; t++) {
                s = env.step(agent.act(s.obs(), s.masks()));
            }
        }
    }

    @Test
    void sampledActionsAreAlwaysLegalUnderTheirMasks() {
        int n = 4;
        try (MicroRtsVecEnv env = env(n, Opponent.RANDOM_BIASED, 1000); Agent agent = TestAgents.untrained(MAP, n)) {
            agent.setTraining(false);
            Step s = env.reset();
            int checked = 0;
            for (int t = 0; t < 400; t++) {
                Action a = agent.act(s.obs(), s.masks());
                for (int i = 0; i < n; i++) {
                    checked += checkLegal(s.masks(), i * env.maskLen(), a, i) ? 1 : 0;
                }
                s = env.step(a);
            }
            assertTrue(checked > 100, "only " + checked + " steps had a unit to move");
        }
    }

    /** Whether env {@code i} had a free unit; if so, asserts each active head chose a legal entry. */
    private static boolean checkLegal(boolean[] masks, int offset, Action a, int i) {
        boolean any = false;
        for (int c = 0; c < CELLS; c++) {
            any |= masks[offset + c];
        }
        if (!any) {
            for (int k = 0; k < 8; k++) {
                assertEquals(0, a.choice(i, k), "no free unit: every head inactive");
            }
            return false;
        }
        int cell = a.choice(i, 0);
        assertTrue(masks[offset + cell], "source cell " + cell + " holds no free unit");
        boolean[] unit = new boolean[78];
        System.arraycopy(masks, offset + CELLS + cell * 78, unit, 0, 78);
        int type = a.choice(i, 1);
        assertTrue(unit[type], "action type " + type);
        // The parameter head of each type: move, harvest, return, produce dir (+ type), attack.
        int[] head = {-1, 2, 3, 4, 5, 7};
        int[] at = {-1, 6, 10, 14, 18, 29};
        for (int k = 2; k < 8; k++) {
            boolean active = k == head[Math.max(type, 0)] || (type == 4 && k == 6);
            if (!active) {
                assertEquals(0, a.choice(i, k), "inactive head " + k + " for type " + type);
            }
        }
        if (type >= 1) {
            assertTrue(unit[at[type] + a.choice(i, head[type])], "parameter of type " + type);
        }
        if (type == 4) {
            assertTrue(unit[22 + a.choice(i, 6)], "produce type");
        }
        return true;
    }

    @Test
    void theStepLimitTruncatesAndRestarts() {
        try (MicroRtsVecEnv env = env(1, Opponent.PASSIVE, 30)) {
            Step s = env.reset();
            int[][] noop = {{0, 0, 0, 0, 0, 0, 0, 0}};
            for (int t = 1; t < 30; t++) {
                s = env.step(noop);
                assertNull(s.outcomes()[0], "step " + t);
                assertFalse(s.terminated()[0] || s.truncated()[0]);
            }
            s = env.step(noop);
            assertTrue(s.truncated()[0]);
            assertFalse(s.terminated()[0]);
            assertEquals(GameOutcome.DRAW, s.outcomes()[0]);
            assertTrue(s.masks()[11] && s.masks()[12], "a new game starts");
        }
    }

    @Test
    void producingAWorkerIsRewardedAtItsWeight() {
        assertEquals(1.0, workerReward(MicroRtsVecEnv.defaultRewardWeights()), 1e-6, "ProduceWorker weighs 1");
        assertEquals(7.0, workerReward(new double[] {0, 0, 7, 0, 0, 0}), 1e-6, "--reward-weights 0,0,7,0,0,0");
        assertEquals(-0.5, workerReward(Train.rewardWeights("10, 1, -0.5, 0.2, 1, 4")), 1e-6, "a negative weight");
        for (String bad : new String[] {"1,2,3", "1,1,1,1,1,x", "1,1,1,1,1,NaN", "1,1,1,1,1,1,1,1,1", ""}) {
            IllegalArgumentException e = assertThrows(IllegalArgumentException.class, () -> Train.rewardWeights(bad));
            assertTrue(e.getMessage().contains("--reward-weights") && e.getMessage().contains("ProduceCombatUnit"),
                    e.getMessage());
        }
    }

    @Test
    void theFirstBarracksIsRewardedWhenItStandsNotWhenItIsOrdered() {
        double[] onlyBarracks = new double[MicroRtsVecEnv.REWARDS.size()];
        int firstBarracks = MicroRtsVecEnv.REWARDS.indexOf("FirstBarracks");
        assertEquals(3, Train.rewardWeights("10,1,1,0.2,1,4,3")[firstBarracks], "our reward's weight given");
        assertEquals(0, Train.rewardWeights("10,1,1,0.2,1,4")[firstBarracks], "Gym-μRTS's six: ours weighs 0");
        onlyBarracks[firstBarracks] = 2.5;
        try (MicroRtsVecEnv env = new MicroRtsVecEnv(MicrortsHome.locate(), MAP, List.of(Opponent.PASSIVE),
                List.of(Seat.PLAYER_0), 1000, onlyBarracks)) {
            env.reset();
            // The worker (cell 11) builds a barracks to its south with the 5 resources it starts with.
            Step s = env.step(new int[][] {{11, 4, 0, 0, 0, 2, 2, 0}});
            assertEquals(0f, s.rewards()[0], "ordered, not yet standing");
            int paidAt = -1;
            double total = 0;
            for (int t = 1; t < 400; t++) {
                s = env.step(new int[][] {{12, 0, 0, 0, 0, 0, 0, 0}});
                if (s.rewards()[0] != 0 && paidAt < 0) {
                    paidAt = t;
                }
                total += s.rewards()[0];
            }
            assertEquals(2.5, total, 1e-6, "paid once, at its weight");
            assertTrue(paidAt >= 100, "paid when the barracks stands (its build takes 200 cycles), step " + paidAt);
        }
    }

    @Test
    void everyHitpointTheAgentLosesIsCountedOnce() {
        double[] onlyLosses = Train.rewardWeights("0,0,0,0,0,0,0,-1");
        assertEquals(MicroRtsVecEnv.REWARDS.size(), onlyLosses.length);
        try (MicroRtsVecEnv env = new MicroRtsVecEnv(MicrortsHome.locate(), MAP, List.of(Opponent.parse("workerrush")),
                List.of(Seat.PLAYER_1), 5000, onlyLosses)) {
            // The agent does nothing while WorkerRush kills its worker (1 hitpoint) and its base (10).
            double total = 0;
            Step s = env.reset();
            for (int t = 0; t < 5000 && s.gameRewards()[0] == null; t++) {
                int free = 0;
                while (free < CELLS - 1 && !s.masks()[free]) {
                    free++;
                }
                s = env.step(new int[][] {{free, 0, 0, 0, 0, 0, 0, 0}});
                total += s.rewards()[0];
            }
            assertEquals(GameOutcome.LOSS, s.outcomes()[0], "the rush won");
            assertEquals(-11, total, 1e-6, "the base's 10 and the worker's 1, each once");
            assertEquals(11, s.gameRewards()[0][MicroRtsVecEnv.REWARDS.indexOf("HitpointsLost")], 1e-9);
        }
    }

    @Test
    void aGamesRawRewardsArriveWithItsEndWhateverTheWeights() {
        double[] none = new double[MicroRtsVecEnv.REWARDS.size()];
        try (MicroRtsVecEnv env = new MicroRtsVecEnv(MicrortsHome.locate(), MAP, List.of(Opponent.PASSIVE),
                List.of(Seat.PLAYER_0), 40, none)) {
            env.reset();
            // The base (cell 12) produces a worker to its south, then the base's worker waits.
            Step s = env.step(new int[][] {{12, 4, 0, 0, 0, 2, 3, 0}});
            int[][] noop = {{11, 0, 0, 0, 0, 0, 0, 0}};
            for (int t = 1; t < 40; t++) {
                assertNull(s.gameRewards()[0], "the game goes on at step " + t);
                assertEquals(0f, s.rewards()[0], "every weight is 0");
                s = env.step(noop);
            }
            assertTrue(s.truncated()[0]);
            double[] game = s.gameRewards()[0];
            assertEquals(MicroRtsVecEnv.REWARDS.size(), game.length);
            assertEquals(1.0, game[MicroRtsVecEnv.REWARDS.indexOf("ProduceWorker")], 1e-9, "one worker made");
            game[MicroRtsVecEnv.REWARDS.indexOf("ProduceWorker")] = 0;
            assertArrayEquals(none, game, 1e-9, "nothing else happened");
            for (int t = 0; t < 40; t++) { // the next game: nothing made, and the tally started again
                s = env.step(noop);
            }
            assertTrue(s.truncated()[0]);
            assertArrayEquals(none, s.gameRewards()[0], 1e-9);
        }
    }

    /** The reward of the base producing a worker to its south (then waiting for it) under {@code weights}. */
    private static double workerReward(double[] weights) {
        try (MicroRtsVecEnv env = new MicroRtsVecEnv(MicrortsHome.locate(), MAP, List.of(Opponent.PASSIVE),
                List.of(Seat.PLAYER_0), 1000, weights)) {
            env.reset();
            // The base (cell 12) produces a worker to its south (direction 2); then wait.
            Step s = env.step(new int[][] {{12, 4, 0, 0, 0, 2, 3, 0}});
            double total = s.rewards()[0];
            for (int t = 0; t < 200 && total == 0; t++) {
                total += env.step(new int[][] {{11, 0, 0, 0, 0, 0, 0, 0}}).rewards()[0];
            }
            return total;
        }
    }

    private static boolean[] unitMask(boolean[] masks, int cell) {
        return slice(masks, CELLS + cell * 78, 78);
    }

    private static boolean[] slice(boolean[] a, int from, int len) {
        boolean[] out = new boolean[len];
        System.arraycopy(a, from, out, 0, len);
        return out;
    }

    private static float[] slice(float[] a, int from, int len) {
        float[] out = new float[len];
        System.arraycopy(a, from, out, 0, len);
        return out;
    }

}
