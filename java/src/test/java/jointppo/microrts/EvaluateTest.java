package jointppo.microrts;

import static org.junit.jupiter.api.Assertions.assertThrows;
import static org.junit.jupiter.api.Assertions.assertTrue;

import java.io.ByteArrayOutputStream;
import java.io.PrintStream;
import java.nio.charset.StandardCharsets;
import java.nio.file.Files;
import java.nio.file.Path;

import org.junit.jupiter.api.Test;
import org.junit.jupiter.api.io.TempDir;

import rts.units.UnitTypeTable;

/** The evaluation main through its arguments: a short evaluation, and the inputs it refuses before any game. */
class EvaluateTest {
    private static final String MODEL = TestAgents.committedModel().toString();

    @Test
    void aShortEvaluationPrintsEachSeatsTallyAndTheTiming() throws Exception {
        String out = printed(() -> Evaluate.run(new String[] {"--checkpoint", MODEL, "--opponent", "passive",
                "--games", "1", "--side", "both", "--max-cycles", "100"}));
        assertTrue(out.contains("game 1 as player 0:") && out.contains("game 1 as player 1:"), out);
        assertTrue(out.contains("vs passive on maps/10x10/basesWorkers10x10.xml as player 1, 1 games:"), out);
        assertTrue(out.contains("getAction over") && out.contains("p99"), out);
        assertTrue(out.contains("first getAction of each game, over 2 games: max "), out);
        assertTrue(out.contains("sampling at temperature " + JointPPOBot.DEFAULT_TEMPERATURE + ", stalls broken at 300:3.0"),
                out);
        String off = printed(() -> Evaluate.run(new String[] {"--checkpoint", MODEL, "--opponent", "passive",
                "--games", "1", "--max-cycles", "10", "--stall", "off", "--temperature", "1"}));
        assertTrue(off.contains("(microrts-10x10-coacai.safetensors, sampling) vs passive"), off);
    }

    @Test
    void theShippedBotPlaysTheSpecialistOfTheMap() throws Exception {
        PrintStream before = System.err;
        ByteArrayOutputStream log = new ByteArrayOutputStream();
        System.setErr(new PrintStream(log, true, StandardCharsets.UTF_8));
        String out;
        try {
            out = printed(() -> Evaluate.run(new String[] {"--shipped", "--opponent", "passive", "--games", "1",
                    "--map", "basesWorkers8x8A", "--max-cycles", "20"}));
        } finally {
            System.setErr(before);
        }
        assertTrue(out.contains("vs passive on maps/8x8/basesWorkers8x8A.xml as player 0, 1 games:"), out);
        String said = log.toString(StandardCharsets.UTF_8);
        assertTrue(said.contains("(the specialist for basesWorkers8x8A)"), said);
        assertThrows(IllegalArgumentException.class, () -> Evaluate.run(new String[] {"--games", "1"}),
                "neither --checkpoint nor --shipped");
    }

    @Test
    void aCheckpointThatCannotBeReadIsRefusedByName(@TempDir Path dir) throws Exception {
        Path missing = dir.resolve("missing.safetensors");
        IllegalArgumentException e = assertThrows(IllegalArgumentException.class,
                () -> Evaluate.run(new String[] {"--checkpoint", missing.toString()}));
        assertTrue(e.getMessage().startsWith("--checkpoint " + missing), e.getMessage());
        Path notAModel = Files.writeString(dir.resolve("notes.safetensors"), "not a checkpoint");
        e = assertThrows(IllegalArgumentException.class,
                () -> Evaluate.run(new String[] {"--checkpoint", notAModel.toString()}));
        assertTrue(e.getMessage().startsWith("--checkpoint " + notAModel), e.getMessage());
    }

    @Test
    void aMapTheModelCannotPlayIsPlayedByTheFallbackFromTheStart() {
        // The 10x10 model readies for 16x16 through the size-free fallback, before any game.
        JointPPOBot bot = new JointPPOBot(new UnitTypeTable(), Path.of(MODEL), false);
        try {
            bot.prepareFor(16, 16);
        } finally {
            bot.close();
        }
    }

    @Test
    void badOptionsAreRefused() {
        for (String[] bad : new String[][] {{"--games", "0"}, {"--side", "2"}, {"--temperature", "-1"},
                {"--greedy", "--temperature", "1"}, {"--opponent", "nobody"}, {"--census", "-5"},
                {"--stall", "300"}, {"--stall", "-1:3"}, {"--stall", "300:0"}, {"--shipped"}}) {
            String[] args = new String[bad.length + 2];
            args[0] = "--checkpoint";
            args[1] = MODEL;
            System.arraycopy(bad, 0, args, 2, bad.length);
            assertThrows(IllegalArgumentException.class, () -> Evaluate.run(args), String.join(" ", bad));
        }
    }

    /** What {@code body} prints to standard output. */
    private static String printed(CommandLine.ThrowingRunnable body) throws Exception {
        PrintStream before = System.out;
        ByteArrayOutputStream captured = new ByteArrayOutputStream();
        System.setOut(new PrintStream(captured, true, StandardCharsets.UTF_8));
        try {
            body.run();
        } finally {
            System.setOut(before);
        }
        return captured.toString(StandardCharsets.UTF_8);
    }
}
