package jointppo.microrts;

import java.io.Closeable;
import java.io.IOException;
import java.io.PrintWriter;
import java.nio.charset.StandardCharsets;
import java.nio.file.Files;
import java.nio.file.Path;
import java.nio.file.StandardOpenOption;
import java.util.EnumMap;
import java.util.LinkedHashMap;
import java.util.List;
import java.util.Locale;
import java.util.Map;
import java.util.stream.Collectors;
import java.util.regex.Matcher;
import java.util.regex.Pattern;
import java.util.stream.IntStream;

import jointppo.Stats;

/**
 * A training run's metrics.jsonl (one line per PPO update) and progress lines: the win rate of
 * the last {@value #RECENT_GAMES} games, overall, per opponent, per seat and per opponent and
 * seat (an opponent can be far harder from one seat than from the other), per map and per map
 * and opponent (a run on several maps learns them at its own pace each), each opponent's raw
 * rewards per game over its last {@value #RECENT_GAMES} games ({@link RecentRewards}), the
 * seconds trained (summed over the sessions of a resumed run, so that an experiment's report
 * says what its budget cost), and the learner's statistics.
 */
final class MetricsLog implements Closeable {
    static final int RECENT_GAMES = 100;
    /** The start of a line {@link #update} writes. */
    private static final Pattern GLOBAL_STEP = Pattern.compile("\\{\"global_step\": (\\d+),");
    /** The training time a line {@link #update} writes records. */
    private static final Pattern TIME_S = Pattern.compile("\"time_s\": ([0-9.]+)");

    private final PrintWriter out;
    private final GameRecord all = new GameRecord(RECENT_GAMES);
    private final Map<String, GameRecord> byOpponent = new LinkedHashMap<>();
    private final Map<String, RecentRewards> rewardsByOpponent = new LinkedHashMap<>();
    private final Map<Seat, GameRecord> bySeat = new EnumMap<>(Seat.class);
    private final Map<String, Map<Seat, GameRecord>> byOpponentSeat = new LinkedHashMap<>();
    private final Map<String, GameRecord> byMap = new LinkedHashMap<>();
    private final Map<String, Map<String, GameRecord>> byMapOpponent = new LinkedHashMap<>();
    private final long startStep;
    private final long startNanos = System.nanoTime();
    /** The seconds the run had trained before this log opened (its last kept line's time_s). */
    private final double priorSeconds;

    /** Env {@code i} plays {@code opponents.get(i)} on {@code maps.get(i)}, the agent in {@code seats.get(i)}. */
    MetricsLog(Path file, List<Opponent> opponents, List<Seat> seats, List<GameMap> maps, long startStep)
            throws IOException {
        this.priorSeconds = trainingSeconds(keepLinesUpTo(file, startStep));
        this.out = new PrintWriter(Files.newBufferedWriter(file, StandardCharsets.UTF_8,
                StandardOpenOption.CREATE, StandardOpenOption.APPEND));
        opponents.forEach(o -> byOpponent.putIfAbsent(o.cliName(), new GameRecord(RECENT_GAMES)));
        opponents.forEach(o -> rewardsByOpponent.putIfAbsent(o.cliName(), new RecentRewards(RECENT_GAMES)));
        seats.forEach(s -> bySeat.putIfAbsent(s, new GameRecord(RECENT_GAMES)));
        for (int i = 0; i < opponents.size(); i++) {
            byOpponentSeat.computeIfAbsent(opponents.get(i).cliName(), k -> new EnumMap<>(Seat.class))
                    .putIfAbsent(seats.get(i), new GameRecord(RECENT_GAMES));
            byMap.putIfAbsent(maps.get(i).name(), new GameRecord(RECENT_GAMES));
            byMapOpponent.computeIfAbsent(maps.get(i).name(), k -> new LinkedHashMap<>())
                    .putIfAbsent(opponents.get(i).cliName(), new GameRecord(RECENT_GAMES));
        }
        this.startStep = startStep;
    }

    /**
     * Drops the lines of {@code file} past {@code startStep} (the updates after the checkpoint a
     * run resumes from, written before it was killed) and a last line a kill tore, so that a
     * resumed run has each update once. Returns the lines kept (none for a fresh run).
     */
    static List<String> keepLinesUpTo(Path file, long startStep) throws IOException {
        if (!Files.exists(file)) {
            return List.of();
        }
        List<String> lines = Files.readAllLines(file, StandardCharsets.UTF_8);
        List<String> kept = lines.stream().takeWhile(l -> {
            Matcher m = GLOBAL_STEP.matcher(l);
            return l.endsWith("}") && m.lookingAt() && Long.parseLong(m.group(1)) <= startStep;
        }).toList();
        if (kept.size() < lines.size()) {
            Files.write(file, kept, StandardCharsets.UTF_8);
        }
        return kept;
    }

    /**
     * The {@code time_s} of the last of a run's {@code lines}, 0 where there is none (a fresh
     * run, or lines written before they recorded it), so that a resumed run's clock goes on
     * from there.
     */
    static double trainingSeconds(List<String> lines) {
        if (lines.isEmpty()) {
            return 0;
        }
        Matcher m = TIME_S.matcher(lines.get(lines.size() - 1));
        return m.find() ? Double.parseDouble(m.group(1)) : 0;
    }

    /**
     * Records a finished game against {@code opponent} on {@code map}, the agent in {@code seat},
     * with its raw rewards summed over the game (any thread).
     */
    void record(Opponent opponent, Seat seat, GameMap map, GameOutcome outcome, double[] gameRewards) {
        all.record(outcome);
        byMap.get(map.name()).record(outcome);
        byMapOpponent.get(map.name()).get(opponent.cliName()).record(outcome);
        byOpponent.get(opponent.cliName()).record(outcome);
        bySeat.get(seat).record(outcome);
        byOpponentSeat.get(opponent.cliName()).get(seat).record(outcome);
        rewardsByOpponent.get(opponent.cliName()).record(gameRewards);
    }

    /** Writes the line of the update {@code s} ends; {@code extra} is more JSON fields or "". */
    void update(Stats s, String extra) {
        double seconds = (System.nanoTime() - startNanos) / 1e9;
        double sps = (s.globalStep() - startStep) / seconds;
        String perOpponent = records(byOpponent);
        String perSeat = records(keyedBySeat(bySeat));
        String perOpponentSeat = nested(byOpponentSeat.entrySet().stream()
                .collect(Collectors.toMap(Map.Entry::getKey, e -> keyedBySeat(e.getValue()), (a, b) -> a,
                        LinkedHashMap::new)));
        out.printf(Locale.ROOT,
                "{\"global_step\": %d, \"update\": %d, \"win_rate\": %s, \"recent_games\": %d, \"games\": %d,"
                        + " \"wins\": %d, \"losses\": %d, \"draws\": %d, \"episodic_return_mean\": %s,"
                        + " \"env_steps_per_s\": %.1f, \"time_s\": %.1f, \"by_opponent\": %s, \"by_seat\": %s, \"by_opponent_seat\": %s,"
                        + " \"by_map\": %s, \"by_map_opponent\": %s,"
                        + " \"game_rewards_by_opponent\": %s, %s\"learner\": %s}%n",
                s.globalStep(), s.updates(), json(all.winRate()), all.recentCount(), all.total(), all.wins(),
                all.losses(), all.draws(), json(s.episodicReturnMean()), sps, priorSeconds + seconds, perOpponent, perSeat, perOpponentSeat,
                records(byMap), nested(byMapOpponent), rewards(rewardsByOpponent),
                extra.isEmpty() ? "" : extra + ", ", s.json());
        out.flush();
        System.out.printf(Locale.ROOT, "update %d  step %d  win rate %.2f over %d games  %.0f steps/s  %s%s%n",
                s.updates(), s.globalStep(), all.winRate(), all.recentCount(), sps, winRates(byOpponent),
                byMap.size() > 1 ? "  maps: " + winRates(byMap) : "");
    }

    /** {@code key rate, ...} for a progress line. */
    private static String winRates(Map<String, GameRecord> byKey) {
        return byKey.entrySet().stream()
                .map(e -> String.format(Locale.ROOT, "%s %.2f", e.getKey(), e.getValue().winRate()))
                .collect(Collectors.joining(", "));
    }

    /** {@code {"outer": {records}, ...}}. */
    private static String nested(Map<String, Map<String, GameRecord>> byKeys) {
        return byKeys.entrySet().stream()
                .map(e -> "\"" + e.getKey() + "\": " + records(e.getValue()))
                .collect(Collectors.joining(", ", "{", "}"));
    }

    private static Map<String, GameRecord> keyedBySeat(Map<Seat, GameRecord> records) {
        Map<String, GameRecord> keyed = new LinkedHashMap<>();
        records.forEach((seat, r) -> keyed.put("p" + seat.player(), r));
        return keyed;
    }

    private static String records(Map<String, GameRecord> byKey) {
        return byKey.entrySet().stream()
                .map(e -> String.format(Locale.ROOT,
                        "\"%s\": {\"win_rate\": %s, \"recent_games\": %d, \"games\": %d, \"draws\": %d}",
                        e.getKey(), json(e.getValue().winRate()), e.getValue().recentCount(), e.getValue().total(),
                        e.getValue().draws()))
                .collect(Collectors.joining(", ", "{", "}"));
    }

    /** Each key's mean raw rewards per game, keyed by the rewards' names (null before any game). */
    private static String rewards(Map<String, RecentRewards> byKey) {
        return byKey.entrySet().stream().map(e -> {
            double[] means = e.getValue().means();
            return IntStream.range(0, means.length)
                    .mapToObj(j -> "\"" + MicroRtsVecEnv.REWARDS.get(j) + "\": " + json(means[j]))
                    .collect(Collectors.joining(", ", "\"" + e.getKey() + "\": {", "}"));
        }).collect(Collectors.joining(", ", "{", "}"));
    }

    private static String json(double v) {
        return Double.isFinite(v) ? Double.toString(v) : "null";
    }

    @Override
    public void close() {
        out.close();
    }
}
