package jointppo.microrts;

import static org.junit.jupiter.api.Assertions.assertEquals;
import static org.junit.jupiter.api.Assertions.assertNotEquals;
import static org.junit.jupiter.api.Assertions.assertThrows;
import static org.junit.jupiter.api.Assertions.assertTrue;

import java.io.ByteArrayOutputStream;
import java.io.PrintStream;
import java.nio.file.Path;
import java.util.Comparator;
import java.util.Set;
import java.util.stream.Collectors;

import org.junit.jupiter.api.Test;
import org.junit.jupiter.api.io.TempDir;

import ai.coac.CoacAI;
import ai.core.AI;
import jointppo.Agent;
import jointppo.Policy;
import rts.GameState;
import rts.PhysicalGameState;
import rts.units.UnitTypeTable;

/**
 * A gridnet model ({@code Train --network gridnet}) is not tied to the map it was trained on:
 * trained on 8x8, the same file plays 8x8, 10x10, 12x12 and 16x16 from either seat, and its
 * training goes on on another map, or on several sizes at once; a model of another network is
 * refused on another map with a message that says so.
 */
class GridnetTest {
    @Test
    void aGridnetTrainedOnOneMapPlaysEveryMapFromEitherSeat(@TempDir Path out) throws Exception {
        Train.run(new CommandLine(new String[] {"--out", out.toString(), "--map", "8x8", "--network", "gridnet",
                "--envs", "2", "--num-steps", "16", "--steps", "64", "--opponent", "randombiased", "--max-steps", "200",
                "--set", "network.channels=[8, 16, 16, 16]"}, Train.OPTIONS, Train.FLAGS), out);
        Path model = out.resolve("final.safetensors");
        try (Agent trained = Agent.load(model)) {
            assertEquals(2, trained.stats().updates());
        }
        // Its training goes on on another map size.
        Path moved = out.resolve("on-10x10");
        Train.run(new CommandLine(new String[] {"--out", moved.toString(), "--resume", model.toString(), "--map", "10x10",
                "--envs", "2", "--num-steps", "16", "--steps", "96", "--opponent", "randombiased", "--max-steps", "200"},
                Train.OPTIONS, Train.FLAGS), moved);
        try (Agent resumed = Agent.load(moved.resolve("final.safetensors"))) {
            assertEquals(3, resumed.stats().updates());
            assertEquals(ObservationEncoder.size(10, 10), resumed.obsDim());
        }
        // ... and on maps of several sizes at once (one env on each), padded to their 12x12 canvas.
        Path several = out.resolve("on-8x8-and-12x12");
        Train.run(new CommandLine(new String[] {"--out", several.toString(), "--resume", model.toString(), "--map",
                "8x8,12x12", "--seat", "0", "--envs", "2", "--num-steps", "16", "--steps", "96", "--opponent",
                "randombiased", "--max-steps", "200"}, Train.OPTIONS, Train.FLAGS), several);
        try (Agent resumed = Agent.load(several.resolve("final.safetensors"))) {
            assertEquals(3, resumed.stats().updates());
            assertEquals(ObservationEncoder.size(12, 12), resumed.obsDim());
        }
        assertTrue(TrainTest.checkpointConfig(several.resolve("final.safetensors")).getAsJsonObject("network")
                .get("padded").getAsBoolean());
        UnitTypeTable utt = new UnitTypeTable();
        for (GameMap map : GameMap.values()) {
            for (int player : new int[] {0, 1}) {
                JointPPOBot bot = new JointPPOBot(utt, model, false);
                try {
                    GameState gs = new GameState(PhysicalGameState.load(
                            MicrortsHome.locate().resolve(map.path()).toString(), utt), utt);
                    String start = units(gs, player);
                    AI passive = new ai.PassiveAI();
                    for (int t = 0; t < 150; t++) {
                        gs.issueSafe(bot.getAction(player, gs));
                        gs.issueSafe(passive.getAction(1 - player, gs));
                        gs.cycle();
                    }
                    assertNotEquals(start, units(gs, player), bot + " did something on " + map + " as player " + player);
                } finally {
                    bot.close();
                }
            }
        }
        // A whole game on a map it never saw ends (CoacAI wins it, or the bot does).
        JointPPOBot bot = new JointPPOBot(utt, model, false);
        try {
            GameOutcome o = Match.play(MicrortsHome.locate(), GameMap.BASES_WORKERS_16X16, utt, bot, new CoacAI(utt), 6000);
            assertNotEquals(GameOutcome.DRAW, o);
        } finally {
            bot.close();
        }
        try (Policy policy = Policy.load(model); Policy big = policy.forMap(16, 16)) {
            assertEquals(ObservationEncoder.size(8, 8), policy.obsDim());
            assertEquals(ObservationEncoder.size(16, 16), big.obsDim());
            assertEquals(policy.numSubActions(), big.numSubActions());
            assertEquals(256 * (1 + ActionMasks.UNIT_MASK), big.maskLen());
            IllegalArgumentException e = assertThrows(IllegalArgumentException.class, () -> policy.forMap(0, 8));
            assertTrue(e.getMessage().contains("0x8 has no cells"), e.getMessage());
            e = assertThrows(IllegalArgumentException.class, () -> policy.forMap(8, -1));
            assertTrue(e.getMessage().contains("width") && e.getMessage().contains("-1"), e.getMessage());
            // Past the machine (and past what a Java int holds): refused, never clamped.
            for (int side : new int[] {46341, 65536, Integer.MAX_VALUE}) {
                e = assertThrows(IllegalArgumentException.class, () -> policy.forMap(side, side));
                assertTrue(e.getMessage().contains("too large"), e.getMessage());
            }
        }
    }

    @Test
    void aModelOfAnotherNetworkIsRefusedOnAnotherMapByName(@TempDir Path dir) throws Exception {
        Path ckpt = dir.resolve("mlp-10x10.safetensors");
        try (Agent agent = TestAgents.untrained(GameMap.BASES_WORKERS_10X10, 1)) {
            agent.save(ckpt);
        }
        try (Policy policy = Policy.load(ckpt)) {
            IllegalArgumentException e = assertThrows(IllegalArgumentException.class, () -> policy.forMap(16, 16));
            assertTrue(e.getMessage().contains("only a gridnet"), e.getMessage());
        }
        // Nor does its training move to another map.
        Path out = dir.resolve("moved");
        Exception refused = assertThrows(Exception.class, () -> Train.run(new CommandLine(new String[] {"--out",
                out.toString(), "--resume", ckpt.toString(), "--map", "16x16", "--envs", "1", "--steps", "64"},
                Train.OPTIONS, Train.FLAGS), out));
        assertTrue(refused.getMessage().contains("only a gridnet's run moves to another map size")
                && refused.getMessage().contains("obs_shape"), refused.getMessage());
        // The bot plays that map all the same, with the size-free fallback gridnet it ships.
        UnitTypeTable utt = new UnitTypeTable();
        JointPPOBot bot = new JointPPOBot(utt, ckpt, false);
        PrintStream err = System.err;
        ByteArrayOutputStream log = new ByteArrayOutputStream();
        try {
            GameState gs = new GameState(PhysicalGameState.load(
                    MicrortsHome.locate().resolve(GameMap.BASES_WORKERS_16X16.path()).toString(), utt), utt);
            System.setErr(new PrintStream(log, true));
            for (int cycle = 0; cycle < 3; cycle++) {
                gs.issueSafe(bot.getAction(0, gs));
                gs.cycle();
            }
        } finally {
            System.setErr(err);
            bot.close();
        }
        String said = log.toString();
        assertTrue(said.contains("16x16 with " + Path.of(JointPPOBot.FALLBACK_MODEL).getFileName()
                + " (the size-free fallback"), said);
        assertEquals(1, said.split("JointPPOBot: playing", -1).length - 1, "said once per game: " + said);
    }

    /** The player's units: type, position, hit points. */
    private static String units(GameState gs, int player) {
        return gs.getPhysicalGameState().getUnits().stream()
                .filter(u -> u.getPlayer() == player)
                .sorted(Comparator.comparingLong(u -> u.getID()))
                .map(u -> u.getType().name + "@" + u.getX() + "," + u.getY() + ":" + u.getHitPoints())
                .collect(Collectors.joining(" "));
    }
}
