package jointppo.microrts;

import static org.junit.jupiter.api.Assertions.assertEquals;
import static org.junit.jupiter.api.Assertions.assertFalse;
import static org.junit.jupiter.api.Assertions.assertNotEquals;
import static org.junit.jupiter.api.Assertions.assertNotSame;
import static org.junit.jupiter.api.Assertions.assertThrows;
import static org.junit.jupiter.api.Assertions.assertTrue;

import java.lang.reflect.Field;
import java.nio.file.Path;
import java.util.Comparator;
import java.util.HashMap;
import java.util.List;
import java.util.Map;
import java.util.stream.Collectors;

import org.junit.jupiter.api.Test;
import org.junit.jupiter.api.io.TempDir;

import ai.coac.CoacAI;
import ai.core.AI;
import jointppo.Agent;
import rts.GameState;
import rts.PhysicalGameState;
import rts.units.Unit;
import rts.units.UnitTypeTable;
import tests.JNIClient;
import tests.JNIVecClient;

/** JointPPOBot as microRTS sees it: a bot that plays whole games and behaves under clone/reset. */
class JointPPOBotTest {
    private static final GameMap MAP = GameMap.BASES_WORKERS_10X10;

    private static Path untrainedCheckpoint(Path dir) {
        return untrainedCheckpoint(dir, 1);
    }

    private static Path untrainedCheckpoint(Path dir, int envs) {
        Path ckpt = dir.resolve("untrained-" + envs + ".safetensors");
        try (Agent agent = TestAgents.untrained(MAP, envs)) {
            agent.save(ckpt);
        }
        return ckpt;
    }

    @Test
    void aCheckpointOfManyEnvsPlaysOneGameOnOneRow(@TempDir Path dir) throws Exception {
        // Trained over 5 envs, the bot still acts on the one row of its game, sampling or greedy.
        UnitTypeTable utt = new UnitTypeTable();
        Path ckpt = untrainedCheckpoint(dir, 5);
        for (boolean greedy : new boolean[] {true, false}) {
            JointPPOBot bot = new JointPPOBot(utt, ckpt, greedy);
            try {
                String start = unitsAfter(bot, utt, 0);
                String after = unitsAfter(bot, utt, 200);
                if (!greedy) { // an untrained greedy policy may well stand still
                    assertNotEquals(start, after, bot + " did something");
                }
            } finally {
                bot.close();
            }
        }
    }

    @Test
    void theBotPlaysAPolicyFileAndFindsItsModelByName(@TempDir Path dir) throws Exception {
        UnitTypeTable utt = new UnitTypeTable();
        Path policy = dir.resolve("untrained.policy.safetensors");
        try (Agent agent = TestAgents.untrained(MAP, 1)) {
            agent.exportPolicy(policy);
        }
        JointPPOBot fromFile = new JointPPOBot(utt, policy, false);
        try {
            Match.play(MicrortsHome.locate(), MAP, utt, fromFile, new ai.PassiveAI(), 100);
        } finally {
            fromFile.close();
        }
        // Built by name as a tournament does: the property, else (in this checkout) the committed model.
        String before = System.getProperty(JointPPOBot.CHECKPOINT_PROPERTY);
        try {
            System.clearProperty(JointPPOBot.CHECKPOINT_PROPERTY);
            assertTrue(JointPPOBot.defaultModel().endsWith(JointPPOBot.DEFAULT_MODEL), JointPPOBot.defaultModel().toString());
            System.setProperty(JointPPOBot.CHECKPOINT_PROPERTY, policy.toString());
            JointPPOBot byName = new JointPPOBot(utt);
            assertEquals(policy.toString(), byName.getParameters().get(0).defaultValue);
            byName.close();
        } finally {
            if (before == null) {
                System.clearProperty(JointPPOBot.CHECKPOINT_PROPERTY);
            } else {
                System.setProperty(JointPPOBot.CHECKPOINT_PROPERTY, before);
            }
        }
    }

    @Test
    void anUntrainedPolicyPlaysWholeGamesAgainstCoacAI(@TempDir Path dir) throws Exception {
        UnitTypeTable utt = new UnitTypeTable();
        Path ckpt = untrainedCheckpoint(dir);
        for (boolean greedy : new boolean[] {true, false}) {
            JointPPOBot bot = new JointPPOBot(utt, ckpt, greedy);
            try {
                // CoacAI eliminates an untrained policy well within the cycle limit: the game ends.
                GameOutcome o = Match.play(MicrortsHome.locate(), MAP, utt, bot, new CoacAI(utt), 5000);
                assertEquals(GameOutcome.LOSS, o, bot + " against CoacAI");
            } finally {
                bot.close();
            }
        }
    }

    @Test
    void theSeedReplaysGamesAndTheTemperatureReachesThePolicy(@TempDir Path dir) throws Exception {
        UnitTypeTable utt = new UnitTypeTable();
        Path ckpt = untrainedCheckpoint(dir);
        JointPPOBot sampling = new JointPPOBot(utt, ckpt, 1f);
        JointPPOBot cold = new JointPPOBot(utt, ckpt, 1e-4f);
        JointPPOBot greedy = new JointPPOBot(utt, ckpt, 0f);
        try {
            sampling.seed(7);
            String first = unitsAfter(sampling, utt, 200);
            sampling.seed(7);
            assertEquals(first, unitsAfter(sampling, utt, 200), "the same seed plays the same game");
            sampling.seed(8);
            assertNotEquals(first, unitsAfter(sampling, utt, 200), "another seed plays another game");
            assertEquals(unitsAfter(greedy, utt, 200), unitsAfter(cold, utt, 200),
                    "a vanishing temperature plays the most likely actions");
            assertEquals(1e-4f, cold.getParameters().get(1).defaultValue);
        } finally {
            sampling.close();
            cold.close();
            greedy.close();
        }
        for (float t : new float[] {-0.5f, 1e-6f, Float.MIN_VALUE, 2e4f, Float.MAX_VALUE}) {
            IllegalArgumentException e = assertThrows(IllegalArgumentException.class,
                    () -> new JointPPOBot(utt, ckpt, t));
            assertTrue(e.getMessage().contains("between 1e-4 and 1e4"), e.getMessage());
        }
        IllegalArgumentException e;
        String before = System.getProperty(JointPPOBot.TEMPERATURE_PROPERTY);
        try {
            System.setProperty(JointPPOBot.TEMPERATURE_PROPERTY, "warm");
            e = assertThrows(IllegalArgumentException.class, JointPPOBot::defaultTemperature);
            assertTrue(e.getMessage().contains(JointPPOBot.TEMPERATURE_PROPERTY), e.getMessage());
            System.setProperty(JointPPOBot.TEMPERATURE_PROPERTY, "0.5");
            assertEquals(0.5f, JointPPOBot.defaultTemperature());
        } finally {
            if (before == null) {
                System.clearProperty(JointPPOBot.TEMPERATURE_PROPERTY);
            } else {
                System.setProperty(JointPPOBot.TEMPERATURE_PROPERTY, before);
            }
        }
    }

    /** The units after {@code cycles} cycles of {@code bot} as player 0 against PassiveAI. */
    @Test
    void aStalledGameIsSampledHotterUntilSomethingChanges(@TempDir Path dir) throws Exception {
        // Greedy bots on a board where nothing happens: one never breaks stalls, the other after 5 cycles.
        UnitTypeTable utt = new UnitTypeTable();
        Path ckpt = untrainedCheckpoint(dir);
        // Without a budget: on a busy machine a cycle past it plays the rest in one pass, whose
        // choices differ from the per-unit passes' and would count as a second choice.
        String budget = System.getProperty(JointPPOBot.BUDGET_PROPERTY);
        System.setProperty(JointPPOBot.BUDGET_PROPERTY, "1e9");
        JointPPOBot steady;
        JointPPOBot breaking;
        try {
            steady = new JointPPOBot(utt, ckpt, 0f, StallBreak.OFF);
            breaking = new JointPPOBot(utt, ckpt, 0f, new StallBreak(5, 1000f));
        } finally {
            if (budget == null) {
                System.clearProperty(JointPPOBot.BUDGET_PROPERTY);
            } else {
                System.setProperty(JointPPOBot.BUDGET_PROPERTY, budget);
            }
        }
        try {
            GameState gs = new GameState(PhysicalGameState.load(
                    MicrortsHome.locate().resolve(MAP.path()).toString(), utt), utt);
            assertEquals(1, choices(breaking, gs), "not stalled yet: the most likely actions");
            for (int t = 0; t < 4; t++) {
                gs.cycle(); // no actions: nothing is made, lost or gathered
            }
            assertEquals(1, choices(breaking, gs), "4 cycles unchanged are not a stall of 5");
            gs.cycle();
            assertTrue(choices(breaking, gs) > 1, "5 cycles unchanged: sampled at temperature 1000");
            assertEquals(1, choices(steady, gs), "StallBreak.OFF stays greedy");
            Unit base = gs.getPhysicalGameState().getUnits().stream()
                    .filter(u -> u.getType().name.equals("Base")).findFirst().orElseThrow();
            base.setHitPoints(base.getHitPoints() - 1);
            assertEquals(1, choices(breaking, gs), "a hitpoint lost is a change: greedy again");
            for (int t = 0; t < 5; t++) {
                gs.cycle();
            }
            assertTrue(choices(breaking, gs) > 1, "stalled again");
            breaking.reset();
            assertEquals(1, choices(breaking, gs), "a new game starts unstalled");
            assertEquals("5:1000.0", breaking.getParameters().get(2).defaultValue);
        } finally {
            steady.close();
            breaking.close();
        }
    }

    /** How many different player actions {@code bot} chooses for player 0 in 20 calls on {@code gs}. */
    private static int choices(JointPPOBot bot, GameState gs) throws Exception {
        java.util.Set<String> seen = new java.util.HashSet<>();
        for (int i = 0; i < 20; i++) {
            seen.add(bot.getAction(0, gs).toString());
        }
        return seen.size();
    }

    private static String unitsAfter(JointPPOBot bot, UnitTypeTable utt, int cycles) throws Exception {
        GameState gs = new GameState(PhysicalGameState.load(
                MicrortsHome.locate().resolve(MAP.path()).toString(), utt), utt);
        AI passive = new ai.PassiveAI();
        for (int t = 0; t < cycles; t++) {
            gs.issueSafe(bot.getAction(0, gs));
            gs.issueSafe(passive.getAction(1, gs));
            gs.cycle();
        }
        return units(gs);
    }

    /** The units of a game state, in ID order: type, owner, position, hit points. */
    private static String units(GameState gs) {
        return gs.getPhysicalGameState().getUnits().stream()
                .sorted(Comparator.comparingLong(Unit::getID))
                .map(u -> u.getType().name + u.getPlayer() + "@" + u.getX() + "," + u.getY() + ":" + u.getHitPoints())
                .collect(Collectors.joining(" "));
    }

    @Test
    void theBotPlaysExactlyAsThePolicyDoesInTheTrainingEnvironment() throws Exception {
        // A deterministic opponent, and greedy actions: the libtorch agent's in the env, the
        // play-only runtime's in the bot, from the committed model (which does something).
        int cycles = 200; // well before the model has beaten the passive bot (the env would restart)
        Path ckpt = TestAgents.committedModel();
        Map<Integer, String> inEnv = new HashMap<>();
        try (Agent agent = Agent.load(ckpt);
                MicroRtsVecEnv env = new MicroRtsVecEnv(MicrortsHome.locate(), MAP, List.of(Opponent.PASSIVE), 100_000)) {
            agent.setTraining(false);
            Field client = MicroRtsVecEnv.class.getDeclaredField("client");
            client.setAccessible(true);
            Field state = JNIClient.class.getDeclaredField("gs");
            state.setAccessible(true);
            JNIClient game = ((JNIVecClient) client.get(env)).clients[0];
            Step s = env.reset();
            GameState gs = (GameState) state.get(game);
            while (gs.getTime() <= cycles) {
                inEnv.putIfAbsent(gs.getTime(), units(gs));
                s = env.step(agent.actGreedy(s.obs(), s.masks()));
                assertFalse(s.terminated()[0], "the game ended before cycle " + cycles);
                gs = (GameState) state.get(game);
            }
        }
        assertNotEquals(inEnv.get(0), inEnv.get(cycles), "the policy did something");
        UnitTypeTable utt = new UnitTypeTable();
        JointPPOBot bot = new JointPPOBot(utt, ckpt, true);
        try {
            GameState gs = new GameState(PhysicalGameState.load(
                    MicrortsHome.locate().resolve(MAP.path()).toString(), utt), utt);
            AI passive = new ai.PassiveAI();
            for (int t = 0; t <= cycles; t++) {
                assertEquals(inEnv.get(t), units(gs), "cycle " + t);
                gs.issueSafe(bot.getAction(0, gs));
                gs.issueSafe(passive.getAction(1, gs));
                gs.cycle();
            }
        } finally {
            bot.close();
        }
    }

    @Test
    void cloneResetAndParametersBehaveAsMicrortsExpects(@TempDir Path dir) throws Exception {
        UnitTypeTable utt = new UnitTypeTable();
        Path ckpt = untrainedCheckpoint(dir);
        JointPPOBot bot = new JointPPOBot(utt, ckpt, true);
        AI copy = bot.clone();
        try {
            assertNotSame(bot, copy);
            assertTrue(copy instanceof JointPPOBot);
            assertEquals(bot.getParameters().size(), copy.getParameters().size());
            assertEquals(ckpt.toString(), bot.getParameters().get(0).defaultValue);
            bot.reset();
            // A clone plays on its own: a game with the clone does not disturb the original.
            Match.play(MicrortsHome.locate(), MAP, utt, copy, new ai.PassiveAI(), 200);
            Match.play(MicrortsHome.locate(), MAP, utt, bot, new ai.PassiveAI(), 200);
        } finally {
            bot.close();
            ((JointPPOBot) copy).close();
        }
    }
}
