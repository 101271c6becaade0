package jointppo.microrts;

import static org.junit.jupiter.api.Assertions.assertEquals;
import static org.junit.jupiter.api.Assertions.assertTrue;

import java.nio.charset.StandardCharsets;
import java.nio.file.Files;
import java.nio.file.Path;
import java.util.List;
import java.util.regex.Matcher;
import java.util.regex.Pattern;

import org.junit.jupiter.api.Test;
import org.junit.jupiter.api.io.TempDir;

import jointppo.Stats;

class MetricsLogTest {
    private static final List<GameMap> TEN = List.of(GameMap.parse("10x10"));

    private static String line(long step, int update) {
        return "{\"global_step\": " + step + ", \"update\": " + update + ", \"win_rate\": 0.5}";
    }

    private static String timedLine(long step, int update, double seconds) {
        return "{\"global_step\": " + step + ", \"update\": " + update + ", \"time_s\": " + seconds + "}";
    }

    @Test
    void aResumedRunDropsTheUpdatesPastItsCheckpointAndATornLine(@TempDir Path dir) throws Exception {
        Path file = dir.resolve("metrics.jsonl");
        Files.write(file, List.of(line(6144, 1), line(12288, 2), line(18432, 3), "{\"global_step\": 24576, \"upd"),
                StandardCharsets.UTF_8);
        new MetricsLog(file, List.of(Opponent.COACAI), List.of(Seat.PLAYER_0), TEN, 12288).close();
        assertEquals(List.of(line(6144, 1), line(12288, 2)), Files.readAllLines(file, StandardCharsets.UTF_8));

        // At the last line's step nothing goes; a fresh run's file is created empty.
        MetricsLog.keepLinesUpTo(file, 12288);
        assertEquals(2, Files.readAllLines(file).size());
        Path fresh = dir.resolve("fresh.jsonl");
        new MetricsLog(fresh, List.of(Opponent.COACAI), List.of(Seat.PLAYER_0), TEN, 0).close();
        assertEquals(List.of(), Files.readAllLines(fresh));
    }

    @Test
    void aResumedRunsTrainingTimeGoesOnFromItsLastKeptLine(@TempDir Path dir) throws Exception {
        Path file = dir.resolve("metrics.jsonl");
        Files.write(file, List.of(timedLine(6144, 1, 10.5), timedLine(12288, 2, 20.5),
                timedLine(18432, 3, 30.5)), StandardCharsets.UTF_8);
        try (MetricsLog log = new MetricsLog(file, List.of(Opponent.COACAI), List.of(Seat.PLAYER_0), TEN, 12288)) {
            log.update(Stats.fromJson("{\"global_step\": 18432, \"updates\": 3, \"episodes\": 0,"
                    + " \"episodic_return_mean\": null, \"last_update\": {}}"), "");
        }
        List<String> lines = Files.readAllLines(file, StandardCharsets.UTF_8);
        assertEquals(3, lines.size());
        Matcher m = Pattern.compile("\"time_s\": ([0-9.]+)").matcher(lines.get(2));
        assertTrue(m.find(), lines.get(2));
        double seconds = Double.parseDouble(m.group(1));
        // The second line's 20.5 s, not the dropped third's 30.5, plus this log's fraction of a second.
        assertTrue(seconds >= 20.5 && seconds < 25, lines.get(2));
        assertEquals(0, MetricsLog.trainingSeconds(MetricsLog.keepLinesUpTo(dir.resolve("absent.jsonl"), 0)));
    }
}
