package jointppo.microrts;

import static org.junit.jupiter.api.Assertions.assertEquals;

import java.nio.charset.StandardCharsets;
import java.nio.file.Files;
import java.nio.file.Path;
import java.util.List;

import org.junit.jupiter.api.Test;
import org.junit.jupiter.api.io.TempDir;

class MetricsLogTest {
    private static final List<GameMap> TEN = List.of(GameMap.parse("10x10"));

    private static String line(long step, int update) {
        return "{\"global_step\": " + step + ", \"update\": " + update + ", \"win_rate\": 0.5}";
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
}
