package jointppo.microrts;

import static org.junit.jupiter.api.Assertions.assertEquals;
import static org.junit.jupiter.api.Assertions.assertThrows;
import static org.junit.jupiter.api.Assertions.assertTrue;

import java.nio.file.Files;
import java.nio.file.Path;
import java.util.List;
import java.util.Set;

import org.junit.jupiter.api.Test;
import org.junit.jupiter.api.io.TempDir;

import com.google.gson.JsonObject;
import com.google.gson.JsonParser;

import jointppo.Agent;

/** The training main end to end on a short run, and its refusals. */
class TrainTest {
    private static CommandLine args(String... a) {
        return new CommandLine(a, Train.OPTIONS, Train.FLAGS);
    }

    @Test
    void aShortRunTrainsAndWritesMetricsAndCheckpoints(@TempDir Path out) throws Exception {
        Train.run(args("--out", out.toString(), "--envs", "4", "--num-steps", "32", "--steps", "1024",
                "--opponent", "randombiased,workerrush", "--loss", "sub-action", "--clip", "0.2",
                "--checkpoint-every", "4", "--max-steps", "100"), out);
        List<String> lines = Files.readAllLines(out.resolve("metrics.jsonl"));
        assertEquals(8, lines.size());
        JsonObject last = JsonParser.parseString(lines.get(7)).getAsJsonObject();
        assertEquals(1024, last.get("global_step").getAsLong());
        assertTrue(last.getAsJsonObject("by_opponent").has("workerrush"));
        // Each opponent's games' raw rewards, per game: their WinLoss sums to wins - losses.
        double winsLessLosses = 0;
        for (String bot : List.of("randombiased", "workerrush")) {
            JsonObject made = last.getAsJsonObject("game_rewards_by_opponent").getAsJsonObject(bot);
            assertEquals(MicroRtsVecEnv.REWARDS, List.copyOf(made.keySet()));
            int games = last.getAsJsonObject("by_opponent").getAsJsonObject(bot).get("games").getAsInt();
            assertTrue(games > 0, bot);
            winsLessLosses += games * made.get("WinLoss").getAsDouble();
        }
        assertEquals(last.get("wins").getAsDouble() - last.get("losses").getAsDouble(), winsLessLosses, 1e-9);
        JsonObject byKind = last.getAsJsonObject("learner").getAsJsonObject("last_update")
                .getAsJsonObject("unclipped_by_kind");
        assertTrue(byKind.getAsJsonObject("sub-action").has("sample_frac"), byKind.toString());
        for (int i = 0; i < 8; i++) { // one line per update, in order
            assertEquals(i + 1, JsonParser.parseString(lines.get(i)).getAsJsonObject().get("update").getAsLong());
        }
        // Checkpoints whenever due, the last update's too.
        assertTrue(Files.isRegularFile(out.resolve("checkpoint-00004.safetensors")));
        assertTrue(Files.isRegularFile(out.resolve("checkpoint-00008.safetensors")));
        try (Agent trained = Agent.load(out.resolve("final.safetensors"))) {
            assertEquals(8, trained.stats().updates());
        }
        assertTrue(Files.readString(out.resolve("command.txt")).contains("--loss sub-action"));
    }

    @Test
    void aModelFileIsAnOpponentToTrainAgainst(@TempDir Path out) throws Exception {
        String model = TestAgents.committedModel().toString();
        Train.run(args("--out", out.toString(), "--envs", "2", "--num-steps", "32", "--steps", "256",
                "--opponent", model, "--max-steps", "60"), out);
        List<String> lines = Files.readAllLines(out.resolve("metrics.jsonl"));
        JsonObject last = JsonParser.parseString(lines.get(lines.size() - 1)).getAsJsonObject();
        // Both seats played against it, and its games ended (cut at 60 steps at the latest).
        assertTrue(last.getAsJsonObject("by_opponent").getAsJsonObject(model).get("games").getAsInt() >= 2,
                last.toString());
        assertEquals(2, last.getAsJsonObject("by_seat").size());
        // The same games split by seat: each seat's count, and the two adding up to the opponent's.
        JsonObject bySeat = last.getAsJsonObject("by_opponent_seat").getAsJsonObject(model);
        assertEquals(java.util.Set.of("p0", "p1"), bySeat.keySet());
        assertEquals(last.getAsJsonObject("by_opponent").getAsJsonObject(model).get("games").getAsInt(),
                bySeat.getAsJsonObject("p0").get("games").getAsInt() + bySeat.getAsJsonObject("p1").get("games").getAsInt());
        assertTrue(bySeat.getAsJsonObject("p0").get("games").getAsInt() > 0, bySeat.toString());
    }

    /** Maps of one size dealt to each opponent's envs after the seats. */
    @Test
    void severalMapsOfOneSizeTrainTogether(@TempDir Path out) throws Exception {
        GameMap a = GameMap.parse("basesWorkers8x8A");
        GameMap four = GameMap.parse("FourBasesWorkers8x8");
        List<Train.Entry> entries = Train.dealEntries("passive,workerrush", 8);
        // Each opponent's 4 envs: seat 0 and 1 on the first map, then on the second.
        assertEquals(List.of(a, a, a, a, four, four, four, four), Train.dealMaps(List.of(a, four), 2, entries));
        List<Opponent> opponents = entries.stream().map(Train.Entry::opponent).toList();
        assertEquals(List.of(), Train.unmet(opponents, Train.dealMaps(List.of(a, four), 2, entries), List.of(a, four)));
        // With 2 envs each, an opponent's two seats take the first map only: the warning says so.
        List<Train.Entry> few = Train.dealEntries("passive,workerrush", 4);
        List<String> warnings = Train.unmet(few.stream().map(Train.Entry::opponent).toList(),
                Train.dealMaps(List.of(a, four), 2, few), List.of(a, four));
        assertEquals(2, warnings.size(), warnings.toString());
        assertTrue(warnings.get(0).startsWith("warning: passive plays no env on FourBasesWorkers8x8"), warnings.toString());
        Train.run(args("--out", out.toString(), "--envs", "4", "--num-steps", "16", "--steps", "128",
                "--map", "basesWorkers8x8A,FourBasesWorkers8x8", "--network", "gridnet", "--opponent", "passive",
                "--max-steps", "50"), out);
        assertTrue(Files.isRegularFile(out.resolve("final.safetensors")));
        assertTrue(Train.overrides(args("--network", "gridnet"), List.of(a, four), 4).stream()
                .noneMatch(o -> o.contains("padded")), "maps of one size are not padded");
    }

    /**
     * Maps of two sizes train one gridnet on their 16x16 canvas, serially and asynchronously (each
     * sampler of the async run gets one of the sizes, and lays it on the whole run's canvas); its
     * checkpoint says so: observations of the canvas, read padded.
     */
    @Test
    void mapsOfSeveralSizesTrainOneGridnetOnTheirCanvas(@TempDir Path out) throws Exception {
        List<String> overrides = Train.overrides(args("--network", "gridnet"),
                List.of(GameMap.BASES_WORKERS_8X8, GameMap.BASES_WORKERS_16X16), 4);
        assertTrue(overrides.contains("obs_dim=" + 27 * 16 * 16), overrides.toString());
        assertTrue(overrides.indexOf(AgentConfig.PADDED) > overrides.indexOf(AgentConfig.gridnet(new Canvas(16, 16)).get(0)),
                "padded amends the gridnet's table: " + overrides);
        for (String learner : List.of("serial", "async")) {
            Path run = out.resolve(learner);
            Train.run(args("--out", run.toString(), "--learner", learner, "--samplers", "2", "--envs", "4",
                    "--num-steps", "16", "--steps", "128", "--map", "8x8,16x16", "--network", "gridnet",
                    "--opponent", "randombiased", "--max-steps", "60", "--set", "network.channels=[8, 16, 16, 16]",
                    "--set", "async.segment_len=16", "--set", "async.max_policy_lag=100"), run);
            JsonObject network = checkpointConfig(run.resolve("final.safetensors")).getAsJsonObject("network");
            assertEquals("gridnet", network.get("kind").getAsString(), learner);
            assertEquals("[27,16,16]", network.get("obs_shape").toString(), learner);
            assertTrue(network.get("padded").getAsBoolean(), learner + ": " + network);
            try (Agent trained = Agent.load(run.resolve("final.safetensors"))) {
                assertEquals(27 * 16 * 16, trained.obsDim(), learner);
                assertTrue(trained.stats().globalStep() >= 128, learner);
            }
            // Each map's games are counted apart, per opponent too.
            List<String> lines = Files.readAllLines(run.resolve("metrics.jsonl"));
            JsonObject last = JsonParser.parseString(lines.get(lines.size() - 1)).getAsJsonObject();
            JsonObject byMap = last.getAsJsonObject("by_map");
            assertEquals(Set.of("8x8", "16x16"), byMap.keySet(), learner);
            int games = byMap.entrySet().stream()
                    .mapToInt(e -> e.getValue().getAsJsonObject().get("games").getAsInt()).sum();
            assertEquals(last.get("games").getAsInt(), games, learner + ": " + byMap);
            assertEquals(Set.of("randombiased"), last.getAsJsonObject("by_map_opponent").getAsJsonObject("16x16")
                    .keySet(), learner);
        }
    }

    /** Any network but the gridnet is refused maps of several sizes, with the maps and their sizes. */
    @Test
    void mapsOfSeveralSizesAreOnlyForTheGridnet(@TempDir Path out) {
        for (String network : List.of("mlp", "cnn")) {
            IllegalArgumentException e = assertThrows(IllegalArgumentException.class, () -> Train.run(args("--out",
                    out.toString(), "--map", "basesWorkers8x8A,NoWhereToRun9x8", "--network", network, "--envs", "2",
                    "--steps", "64"), out));
            assertTrue(e.getMessage().contains("maps of several sizes (basesWorkers8x8A 8x8, NoWhereToRun9x8 9x8)")
                    && e.getMessage().contains("only the gridnet trains on several sizes")
                    && e.getMessage().contains("not --network " + network), e.getMessage());
        }
        IllegalArgumentException e = assertThrows(IllegalArgumentException.class, () -> Train.run(args("--out",
                out.toString(), "--map", "8x8,16x16", "--envs", "2", "--steps", "64"), out));
        assertTrue(e.getMessage().contains("only the gridnet trains on several sizes"), "mlp by default: " + e.getMessage());
        // Resumed: the committed MLP model stays on its own map.
        e = assertThrows(IllegalArgumentException.class, () -> Train.run(args("--out", out.toString(), "--resume",
                TestAgents.committedModel().toString(), "--map", "10x10,16x16", "--envs", "2", "--steps", "64"), out));
        assertTrue(e.getMessage().contains("maps of several sizes (10x10 10x10, 16x16 16x16)")
                && e.getMessage().contains("only the gridnet trains on several sizes"), e.getMessage());
        assertTrue(Files.notExists(out.resolve("metrics.jsonl")), "refused before anything ran");
        // On another size alone it is refused too, saying why.
        e = assertThrows(IllegalArgumentException.class, () -> Train.run(args("--out", out.toString(), "--resume",
                TestAgents.committedModel().toString(), "--map", "8x8", "--envs", "2", "--steps", "64"), out));
        assertTrue(e.getMessage().contains("only a gridnet's run moves to another map size"), e.getMessage());
    }

    /** An MLP run resumed with its own map named (as `jointppo experiment` resumes a run) goes on. */
    @Test
    void anMlpRunResumesWhenItsOwnMapIsNamed(@TempDir Path out) throws Exception {
        Path first = out.resolve("first");
        Train.run(args("--out", first.toString(), "--map", "8x8", "--envs", "2", "--num-steps", "16", "--steps", "32",
                "--opponent", "passive"), first);
        Path resumed = out.resolve("resumed");
        Train.run(args("--out", resumed.toString(), "--map", "8x8", "--resume",
                first.resolve("final.safetensors").toString(), "--envs", "2", "--num-steps", "16", "--steps", "64",
                "--opponent", "passive"), resumed);
        try (Agent trained = Agent.load(resumed.resolve("final.safetensors"))) {
            assertEquals(64, trained.stats().globalStep(), "the resumed run went on to its budget");
            assertEquals(2, trained.stats().updates());
        }
    }

    /** The agent config a checkpoint holds (its safetensors header's {@code config}). */
    static JsonObject checkpointConfig(Path checkpoint) throws java.io.IOException {
        byte[] bytes = Files.readAllBytes(checkpoint);
        int n = (int) java.nio.ByteBuffer.wrap(bytes, 0, 8).order(java.nio.ByteOrder.LITTLE_ENDIAN).getLong();
        JsonObject header = JsonParser.parseString(new String(bytes, 8, n, java.nio.charset.StandardCharsets.UTF_8))
                .getAsJsonObject();
        return JsonParser.parseString(header.getAsJsonObject("__metadata__").get("config").getAsString())
                .getAsJsonObject();
    }

    @Test
    void anEntryCanFixTheSeatOfItsEnvs(@TempDir Path out) throws Exception {
        // Dealt round-robin: workerrush@1 sits the agent as player 1 in both of its envs, and the
        // plain entries alternate as --seat both says, workerrush's own envs counted apart.
        List<Train.Entry> entries = Train.dealEntries("workerrush@1,workerrush,coacai", 6);
        assertEquals(List.of(Seat.PLAYER_1, Seat.PLAYER_0, Seat.PLAYER_0, Seat.PLAYER_1, Seat.PLAYER_1, Seat.PLAYER_1),
                Train.dealSeats("both", entries));
        assertEquals(Opponent.parse("workerrush"), Train.Entry.parse("workerrush@1").opponent());
        assertEquals(List.of(Seat.PLAYER_1, Seat.PLAYER_0),
                Train.dealSeats("0", List.of(Train.Entry.parse("passive@1"), Train.Entry.parse("passive"))));
        IllegalArgumentException e = assertThrows(IllegalArgumentException.class,
                () -> Train.dealEntries("coacai,nobody@1", 2));
        assertTrue(e.getMessage().contains("nobody"), e.getMessage());
        // Through a run: every game against passive was played from seat 1.
        Train.run(args("--out", out.toString(), "--envs", "2", "--num-steps", "32", "--steps", "192",
                "--opponent", "passive@1", "--max-steps", "40"), out);
        List<String> lines = Files.readAllLines(out.resolve("metrics.jsonl"));
        JsonObject last = JsonParser.parseString(lines.get(lines.size() - 1)).getAsJsonObject();
        assertEquals(Set.of("p1"), last.getAsJsonObject("by_opponent_seat").getAsJsonObject("passive").keySet());
        assertTrue(last.getAsJsonObject("by_seat").getAsJsonObject("p1").get("games").getAsInt() >= 2, last.toString());
    }

    @Test
    void aSignalStopsTheRunAtACheckpointInsteadOfCrashingIt(@TempDir Path out) throws Exception {
        // A training JVM of its own, sent SIGTERM once it has trained: it saves and exits cleanly.
        List<String> command = new java.util.ArrayList<>(List.of(
                Path.of(System.getProperty("java.home"), "bin", "java").toString(),
                "-cp", System.getProperty("java.class.path")));
        for (String p : List.of("jointppo.library.path", "jointppo.microrts.home")) {
            command.add("-D" + p + "=" + System.getProperty(p));
        }
        command.addAll(List.of("-XX:ErrorFile=" + out.resolve("hs_err_%p.log"), "jointppo.microrts.Train",
                "--out", out.toString(), "--envs", "2", "--num-steps", "32", "--steps", "100000000",
                "--opponent", "randombiased", "--max-steps", "300"));
        Process train = new ProcessBuilder(command).redirectErrorStream(true).start();
        StringBuilder seen = new StringBuilder();
        try (var lines = new java.io.BufferedReader(new java.io.InputStreamReader(train.getInputStream()))) {
            String line;
            boolean signalled = false;
            while ((line = lines.readLine()) != null) {
                seen.append(line).append('\n');
                if (!signalled && line.startsWith("update 2 ")) {
                    train.toHandle().destroy(); // SIGTERM, the output still readable
                    signalled = true;
                }
            }
        }
        assertEquals(143, train.waitFor(), seen.toString()); // the JVM's exit status on SIGTERM
        assertTrue(seen.toString().contains("stopped by a signal"), seen.toString());
        try (Agent saved = Agent.load(out.resolve("checkpoint.safetensors"))) {
            assertTrue(saved.stats().updates() >= 2);
        }
        try (var files = Files.list(out)) {
            assertTrue(files.noneMatch(f -> f.getFileName().toString().startsWith("hs_err")), "the JVM crashed");
        }
    }

    @Test
    void aShortAsynchronousRunTrains(@TempDir Path out) throws Exception {
        Train.run(args("--out", out.toString(), "--learner", "async", "--samplers", "2", "--envs", "4",
                "--num-steps", "32", "--steps", "512", "--opponent", "randombiased", "--max-steps", "300",
                "--set", "async.segment_len=32", "--set", "async.max_policy_lag=100"), out);
        List<String> lines = Files.readAllLines(out.resolve("metrics.jsonl"));
        JsonObject last = JsonParser.parseString(lines.get(lines.size() - 1)).getAsJsonObject();
        assertTrue(last.getAsJsonObject("async").getAsJsonObject("accounting").get("trained").getAsLong() > 0);
        try (Agent trained = Agent.load(out.resolve("final.safetensors"))) {
            assertTrue(trained.stats().globalStep() >= 512);
        }
    }

    @Test
    void badOptionsAreRefused(@TempDir Path out) {
        assertThrows(IllegalArgumentException.class, () -> Train.run(args("--learner", "hogwild"), out));
        assertThrows(IllegalArgumentException.class,
                () -> Train.run(args("--learner", "async", "--envs", "3", "--samplers", "2"), out));
        assertThrows(IllegalArgumentException.class, () -> Train.run(args("--opponent", "nobody"), out));
        assertThrows(IllegalArgumentException.class, () -> args("--bogus", "1"));
        assertThrows(IllegalArgumentException.class,
                () -> Train.run(args("--envs", "2", "--steps", "64", "--w", "2"), out));
        Path missing = out.resolve("missing.safetensors");
        IllegalArgumentException e = assertThrows(IllegalArgumentException.class,
                () -> Train.run(args("--resume", missing.toString(), "--envs", "2", "--steps", "64"), out));
        assertTrue(e.getMessage().startsWith("--resume " + missing), e.getMessage());
    }
}
