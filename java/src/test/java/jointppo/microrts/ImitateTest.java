package jointppo.microrts;

import static org.junit.jupiter.api.Assertions.assertEquals;
import static org.junit.jupiter.api.Assertions.assertFalse;
import static org.junit.jupiter.api.Assertions.assertThrows;
import static org.junit.jupiter.api.Assertions.assertTrue;

import java.nio.file.Files;
import java.nio.file.Path;
import java.util.Arrays;
import java.util.Set;

import org.junit.jupiter.api.Test;
import org.junit.jupiter.api.io.TempDir;

import jointppo.Agent;
import rts.units.UnitTypeTable;

/**
 * Behaviour cloning from a scripted bot's games: its actions, in the agent's encoding and seat,
 * are legal under the agent's masks; the agent learns them (the loss falls) and the checkpoint
 * goes on training with Train --resume; noise in play makes a deterministic pairing's games differ;
 * games on maps of several sizes lie on their canvas.
 */
class ImitateTest {
    @Test
    void aScriptedBotsGamesTeachAGridnetThatTrainsOn(@TempDir Path dir) throws Exception {
        GameMap map = GameMap.BASES_WORKERS_8X8;
        Demonstrations d = new Demonstrations(Canvas.of(map));
        int rows = d.record(MicrortsHome.locate(), new UnitTypeTable(), map, Opponent.parse("workerrush"),
                Opponent.PASSIVE, Seat.PLAYER_1, 1, 150, 0, 1);
        assertEquals(rows, d.rows());
        assertTrue(d.rows() > 20, d.rows() + " rows");
        assertEquals(0, d.skipped(), "a worker rush does nothing the masks forbid");
        try (Agent agent = TestAgents.untrained(map, 2, AgentConfig.gridnet(Canvas.of(map)).toArray(new String[0]))) {
            float before = agent.imitate(d.obs(), d.masks(), d.actions(), 1, 64);
            float after = agent.imitate(d.obs(), d.masks(), d.actions(), 20, 64);
            assertTrue(after < before, "loss " + before + " -> " + after);
        }
        Path ckpt = dir.resolve("imitated.safetensors");
        Imitate.run(new CommandLine(new String[] {"--out", ckpt.toString(), "--expert", "workerrush", "--opponent",
                "passive", "--map", "8x8", "--games", "1", "--max-cycles", "100", "--epochs", "2", "--network", "gridnet",
                "--envs", "2", "--num-steps", "16", "--steps", "64"}, Imitate.OPTIONS, Set.of()));
        assertTrue(Files.isRegularFile(ckpt));
        Path out = dir.resolve("train");
        Train.run(new CommandLine(new String[] {"--out", out.toString(), "--resume", ckpt.toString(), "--envs", "2",
                "--map", "8x8", "--steps", "64", "--max-steps", "50", "--opponent", "passive"}, Train.OPTIONS, Train.FLAGS),
                out);
        assertTrue(Files.isRegularFile(out.resolve("final.safetensors")));
    }

    @Test
    void noiseMakesTheGamesOfDeterministicBotsPartWaysAndKeepsTheExpertsLabels() throws Exception {
        GameMap map = GameMap.BASES_WORKERS_8X8;
        UnitTypeTable utt = new UnitTypeTable();
        Opponent expert = Opponent.parse("workerrush");
        Demonstrations plain = new Demonstrations(Canvas.of(map));
        plain.record(MicrortsHome.locate(), utt, map, expert, Opponent.parse("lightrush"), Seat.PLAYER_0, 2, 300, 0, 1);
        assertEquals(0, plain.rows() % 2, "two noiseless games of two scripted bots are one game twice");
        int half = plain.rows() / 2;
        float[] obs = plain.obs();
        int dim = obs.length / plain.rows();
        assertTrue(Arrays.equals(obs, 0, half * dim, obs, half * dim, 2 * half * dim));

        Demonstrations noisy = new Demonstrations(Canvas.of(map));
        noisy.record(MicrortsHome.locate(), utt, map, expert, Opponent.parse("lightrush"), Seat.PLAYER_0, 2, 300, 0.3, 1);
        assertTrue(noisy.rows() > 20, noisy.rows() + " rows");
        assertFalse(Arrays.equals(plain.obs(), noisy.obs()), "noise changes the states the expert meets");
        assertEquals(0, noisy.skipped(), "the rows hold the expert's own (legal) choices, not the random ones");
        IllegalArgumentException e = assertThrows(IllegalArgumentException.class,
                () -> noisy.record(MicrortsHome.locate(), utt, map, expert, Opponent.PASSIVE, Seat.PLAYER_0, 1, 10, 1.5, 1));
        assertTrue(e.getMessage().contains("noise"), e.getMessage());
    }

    /** Games on maps of several sizes lie on their canvas, and teach a padded gridnet. */
    @Test
    void gamesOnMapsOfSeveralSizesLieOnTheirCanvas(@TempDir Path dir) throws Exception {
        Canvas canvas = new Canvas(10, 10);
        Demonstrations d = new Demonstrations(canvas);
        d.record(MicrortsHome.locate(), new UnitTypeTable(), GameMap.BASES_WORKERS_8X8, Opponent.parse("workerrush"),
                Opponent.PASSIVE, Seat.PLAYER_1, 1, 150, 0, 1);
        assertTrue(d.rows() > 20, d.rows() + " rows");
        assertEquals(0, d.skipped(), "the actions' cells are the canvas's");
        float[] obs = d.obs();
        float[] actions = d.actions();
        int dim = canvas.obsDim();
        for (int r = 0; r < d.rows(); r++) {
            int cell = (int) actions[r * MicroRtsVecEnv.SUB_ACTIONS];
            assertTrue(cell / 10 < 8 && cell % 10 < 8, "row " + r + " acts at canvas cell " + cell);
            for (int c = 0; c < canvas.cells(); c++) {
                float ones = 0;
                for (int p = 0; p < ObservationEncoder.CHANNELS; p++) {
                    ones += obs[r * dim + p * canvas.cells() + c];
                }
                assertEquals(c / 10 < 8 && c % 10 < 8 ? 5 : 0, ones, "row " + r + " cell " + c);
            }
        }
        assertThrows(IllegalArgumentException.class, () -> d.record(MicrortsHome.locate(), new UnitTypeTable(),
                GameMap.BASES_WORKERS_16X16, Opponent.PASSIVE, Opponent.PASSIVE, Seat.PLAYER_0, 1, 10, 0, 1));
        // More rows than one array holds are refused as they come, not by an overflow at the end.
        Demonstrations full = new Demonstrations(canvas, 10L * canvas.maskLen());
        IllegalStateException e0 = assertThrows(IllegalStateException.class, () -> full.record(MicrortsHome.locate(),
                new UnitTypeTable(), GameMap.BASES_WORKERS_8X8, Opponent.parse("workerrush"), Opponent.PASSIVE,
                Seat.PLAYER_0, 1, 150, 0, 1));
        assertTrue(e0.getMessage().contains("10 rows of " + canvas.maskLen() + " mask entries")
                && e0.getMessage().contains("record fewer games"), e0.getMessage());
        assertEquals(10, full.rows());

        Path ckpt = dir.resolve("imitated.safetensors");
        Imitate.run(new CommandLine(new String[] {"--out", ckpt.toString(), "--expert", "workerrush", "--opponent",
                "passive", "--map", "8x8,10x10", "--games", "1", "--max-cycles", "100", "--epochs", "2", "--network",
                "gridnet", "--envs", "2", "--num-steps", "16", "--steps", "64"}, Imitate.OPTIONS, Set.of()));
        com.google.gson.JsonObject network = TrainTest.checkpointConfig(ckpt).getAsJsonObject("network");
        assertEquals("[27,10,10]", network.get("obs_shape").toString());
        assertTrue(network.get("padded").getAsBoolean(), network.toString());
        IllegalArgumentException e = assertThrows(IllegalArgumentException.class, () -> Imitate.run(new CommandLine(
                new String[] {"--out", ckpt.toString(), "--expert", "workerrush", "--map", "8x8,10x10",
                        "--network", "mlp"}, Imitate.OPTIONS, Set.of())));
        assertTrue(e.getMessage().contains("only the gridnet trains on several sizes"), e.getMessage());
    }
}
