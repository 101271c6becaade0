package jointppo.microrts;

import java.io.IOException;
import java.nio.file.Files;
import java.nio.file.Path;
import java.nio.file.StandardCopyOption;
import java.nio.file.StandardOpenOption;
import java.util.ArrayList;
import java.util.Arrays;
import java.util.List;
import java.util.Locale;
import java.util.Set;

import com.google.gson.JsonObject;
import com.google.gson.JsonParser;

import jointppo.Action;
import jointppo.Agent;
import jointppo.AsyncTraining;
import jointppo.Stats;

/**
 * Trains a jointppo agent on Gym-microRTS. With the serial learner this loop owns the
 * environments and calls the native learner once per tick, batched over the envs (act, step,
 * observe; the observe that completes a rollout runs the PPO update) until the rollout in which
 * {@code --steps} env steps are reached is trained on; with the asynchronous one the native samplers step the environments from
 * their own threads. Writes {@code metrics.jsonl} (one line per PPO update: the win rate of
 * recent games, the learner's statistics, for async also policy lag and segment accounting),
 * {@code checkpoint.safetensors} every few updates (serial), {@code final.safetensors} at the
 * end, and {@code command.txt}, how the run was started.
 */
public final class Train {
    static final String USAGE = """
            usage: Train --out DIR [--map 10x10] [--opponent coacai[,randombiased,...]] [--seat both|0|1]
                         [--envs 24] [--steps 1000000] [--num-steps 256] [--max-steps 2000]
                         [--loss compound|sub-action|mix-ratio|mix-loss] [--w 0.5] [--clip 0.1]
                         [--seed 1] [--network mlp|cnn|gridnet] [--learner serial|async] [--samplers 2]
                         [--checkpoint-every 10] [--resume CKPT] [--set key.path=value ...]
                         [--reward-weights 10,1,1,0.2,1,4,0,0] [--competition-cycles]
              opponents are dealt to the envs round-robin (any bot Opponent knows, by short or class name,
              or a model file, FILE.safetensors: an earlier checkpoint to play against itself);
              --seat both: each opponent's envs alternate between the agent as player 0 and as player 1;
              an entry NAME@0 or NAME@1 seats the agent as that player in all of its envs, whatever --seat says;
              --steps counts env steps (unit actions), --max-steps too (a game cut there is a draw);
              --competition-cycles: a game also ends, a draw, at the competition's cycle limit for its map
              (3000 cycles up to 8x8, 4000 to 16x16, 5000 to 24x24, 6000 to 32x32, 8000 beyond);
              --reward-weights weigh WinLoss, ResourceGather, ProduceWorker, ProduceBuilding, Attack,
              ProduceCombatUnit (Gym-μRTS's six, its weights by default), then ours: FirstBarracks (a
              barracks completed while none stands) and HitpointsLost (the hitpoints the agent's units lost;
              weigh it negative); 6 to 8 numbers, those left off weigh 0; a resumed run takes them from
              here, not the checkpoint;
              --resume CKPT continues a run; its --set overrides change hyperparameters (e.g. learning_rate,
              total_timesteps, ent_coef), not what shapes the agent (num_envs, num_steps, network); with
              --map, a gridnet's run goes on on that map size, or on those maps of several sizes
              --map 8x8|10x10|12x12|16x16 (basesWorkers), a competition map's name (basesWorkers8x8A,
              NoWhereToRun9x8, ...) or any microRTS map file; several, comma-separated, are dealt to each
              opponent's envs after the seats (its k-th env plays map (k / seats) mod maps); maps of several
              sizes train only a gridnet (--network gridnet, or --resume of a gridnet's checkpoint): each
              map is laid out in the top-left corner of the largest height x largest width, zero-padded
              async: --envs are split over --samplers threads, --resume and checkpoints are serial only""";
    static final Set<String> FLAGS = Set.of("competition-cycles");
    static final Set<String> OPTIONS = Set.of("out", "map", "opponent", "envs", "steps", "num-steps",
            "max-steps", "network", "loss", "w", "clip", "seed", "learner", "samplers", "checkpoint-every",
            "resume", "seat", "reward-weights");

    private Train() {}

    public static void main(String[] args) throws Exception {
        CommandLine.run(USAGE, () -> {
            CommandLine cl = new CommandLine(args, OPTIONS, FLAGS);
            run(cl, Path.of(cl.required("out")));
        });
    }

    static void run(CommandLine cl, Path out) throws IOException {
        String learner = cl.get("learner", "serial");
        if (!learner.equals("serial") && !learner.equals("async")) {
            throw new IllegalArgumentException("--learner must be serial or async");
        }
        List<GameMap> mapsGiven = Arrays.stream(cl.get("map", "10x10").split(",")).map(String::trim)
                .map(GameMap::parse).toList();
        checkSizes(cl, mapsGiven);
        int envs = cl.getInt("envs", 24);
        List<Entry> entries = dealEntries(cl.get("opponent", "coacai"), envs);
        List<Opponent> opponents = entries.stream().map(Entry::opponent).toList();
        List<Seat> seats = dealSeats(cl.get("seat", "both"), entries);
        List<GameMap> maps = dealMaps(mapsGiven, Seat.parse(cl.get("seat", "both"), "--seat").size(), entries);
        unmet(opponents, maps, mapsGiven).forEach(System.err::println);
        List<String> overrides = overrides(cl, mapsGiven, envs);
        double[] rewardWeights = rewardWeights(cl.get("reward-weights", null));
        Files.createDirectories(out);
        Files.writeString(out.resolve("command.txt"), "Train " + String.join(" ", cl.original()) + "\n",
                StandardOpenOption.CREATE, StandardOpenOption.APPEND);
        if (learner.equals("serial")) {
            trainSerial(cl, out, mapsGiven, maps, opponents, seats, overrides, rewardWeights);
        } else {
            trainAsync(cl, out, Canvas.of(mapsGiven), maps, opponents, seats, overrides, rewardWeights);
        }
    }

    /**
     * Refuses maps of several sizes to a new agent of any network but the gridnet (a resumed
     * one's network is the checkpoint's, which {@link #resume} checks).
     */
    static void checkSizes(CommandLine cl, List<GameMap> maps) {
        if (!GameMap.oneSize(maps) && !cl.has("resume") && !cl.get("network", "mlp").equals("gridnet")) {
            throw new IllegalArgumentException("--map " + cl.get("map", "") + ": " + severalSizes(maps)
                    + ", not --network " + cl.get("network", "mlp"));
        }
    }

    /**
     * What refuses {@code maps} of several sizes to any network but the gridnet: its weights do
     * not depend on the map (it reads each padded observation at its own map's extent), the other
     * networks' follow the one map they were made for.
     */
    private static String severalSizes(List<GameMap> maps) {
        return "maps of several sizes ("
                + String.join(", ", maps.stream().map(m -> m.name() + " " + m.width() + "x" + m.height()).toList())
                + "): only the gridnet trains on several sizes (--network gridnet, or --resume of a gridnet's checkpoint)";
    }

    /** The serial loop over envs playing {@code maps}, dealt from {@code mapsGiven} (whose canvas they share). */
    private static void trainSerial(CommandLine cl, Path out, List<GameMap> mapsGiven, List<GameMap> maps,
            List<Opponent> opponents, List<Seat> seats, List<String> overrides, double[] rewardWeights)
            throws IOException {
        int envs = opponents.size();
        long steps = cl.getLong("steps", 1_000_000);
        int checkpointEvery = cl.getInt("checkpoint-every", 10);
        // Installed first and released last: shutdown waits until the agent is saved and freed.
        StopSignal stop = StopSignal.install();
        try (Agent agent = agentFor(cl, mapsGiven, overrides);
                MicroRtsVecEnv env = cycleLimits(cl, new MicroRtsVecEnv(MicrortsHome.locate(), maps,
                        Canvas.of(mapsGiven), opponents, seats, cl.getInt("max-steps", 2000), rewardWeights));
                MetricsLog metrics = new MetricsLog(out.resolve("metrics.jsonl"), opponents, seats, maps,
                        agent.stats().globalStep())) {
            if (agent.numEnvs() != envs || agent.obsDim() != env.obsDim()) {
                throw new IllegalArgumentException("the checkpoint's agent has " + agent.numEnvs()
                        + " envs and observations of " + agent.obsDim() + ", the run " + envs + " and " + env.obsDim());
            }
            Step s = env.reset();
            // Counted here, not read from the agent every tick: each observe adds one step per env.
            // Past the budget the loop goes on to the end of the rollout, so that it is trained on.
            long step = agent.stats().globalStep();
            boolean done = false;
            while (!done) {
                if (stop.requested()) {
                    agent.save(out.resolve("checkpoint.safetensors"));
                    System.out.printf(Locale.ROOT, "stopped by a signal at step %d: resume with --resume %s%n",
                            agent.stats().globalStep(), out.resolve("checkpoint.safetensors"));
                    return;
                }
                Action a = agent.act(s.obs(), s.masks());
                Step next = env.step(a);
                boolean updated = agent.observe(next.rewards(), next.terminated(), next.truncated(), next.obs());
                step += envs;
                for (int i = 0; i < envs; i++) {
                    if (next.outcomes()[i] != null) {
                        metrics.record(opponents.get(i), seats.get(i), maps.get(i), next.outcomes()[i],
                                next.gameRewards()[i]);
                    }
                }
                s = next;
                if (updated) {
                    Stats stats = agent.stats();
                    step = stats.globalStep();
                    done = step >= steps;
                    metrics.update(stats, "");
                    if (stats.updates() % checkpointEvery == 0) {
                        checkpoint(agent, out, stats.updates());
                    }
                }
            }
            agent.save(out.resolve("final.safetensors"));
        } finally {
            stop.done();
        }
    }

    /** {@code env}, its games cut at the competition's cycle limits where {@code --competition-cycles} says so. */
    private static MicroRtsVecEnv cycleLimits(CommandLine cl, MicroRtsVecEnv env) {
        return cl.has("competition-cycles") ? env.cutAtCycles(GameMap::competitionCycles) : env;
    }

    /** Writes {@code checkpoint.safetensors} and a copy named by the update count. */
    private static void checkpoint(Agent agent, Path out, long updates) throws IOException {
        agent.save(out.resolve("checkpoint.safetensors"));
        Files.copy(out.resolve("checkpoint.safetensors"),
                out.resolve(String.format(Locale.ROOT, "checkpoint-%05d.safetensors", updates)),
                StandardCopyOption.REPLACE_EXISTING);
    }

    /**
     * The native samplers over envs playing {@code maps}, each sampler's share laid out on the
     * whole run's {@code canvas}, the agent's.
     */
    private static void trainAsync(CommandLine cl, Path out, Canvas canvas, List<GameMap> maps,
            List<Opponent> opponents, List<Seat> seats, List<String> overrides, double[] rewardWeights)
            throws IOException {
        if (cl.has("resume")) {
            throw new IllegalArgumentException("--resume is for the serial learner");
        }
        int samplers = cl.getInt("samplers", 2);
        int envs = opponents.size();
        if (samplers < 1 || envs % samplers != 0) {
            throw new IllegalArgumentException("--envs " + envs + " must split evenly over --samplers " + samplers);
        }
        int perSampler = envs / samplers;
        List<String> o = new ArrayList<>(overrides);
        o.add("num_envs=" + perSampler);
        o.add("async.samplers=" + samplers);
        o.add("async.batch_size=" + envs * cl.getInt("num-steps", 256));
        int maxSteps = cl.getInt("max-steps", 2000);
        try (MetricsLog metrics = new MetricsLog(out.resolve("metrics.jsonl"), opponents, seats, maps, 0)) {
            List<MicroRtsVecEnv> opened = java.util.Collections.synchronizedList(new ArrayList<>());
            try (Agent agent = AsyncTraining.train(AgentConfig.paperPreset(), o, i -> {
                List<Opponent> mine = opponents.subList(i * perSampler, (i + 1) * perSampler);
                MicroRtsVecEnv env = cycleLimits(cl, new MicroRtsVecEnv(MicrortsHome.locate(),
                        maps.subList(i * perSampler, (i + 1) * perSampler), canvas, mine,
                        seats.subList(i * perSampler, (i + 1) * perSampler), maxSteps, rewardWeights));
                opened.add(env);
                return new MicroRtsBatchEnv(env, mine, metrics);
            }, json -> {
                JsonObject update = JsonParser.parseString(json).getAsJsonObject();
                metrics.update(Stats.fromJson(update.get("learner").toString()), "\"async\": " + update.get("async"));
            })) {
                agent.save(out.resolve("final.safetensors"));
            } finally {
                opened.forEach(MicroRtsVecEnv::close);
            }
        }
    }

    /** {@code --reward-weights}' comma-separated numbers, else Gym-μRTS's. */
    static double[] rewardWeights(String given) {
        if (given == null) {
            return MicroRtsVecEnv.defaultRewardWeights();
        }
        String[] parts = given.split(",", -1);
        double[] weights = new double[parts.length];
        try {
            for (int i = 0; i < parts.length; i++) {
                weights[i] = Double.parseDouble(parts[i].trim());
            }
            return MicroRtsVecEnv.checkedRewardWeights(weights);
        } catch (IllegalArgumentException e) {
            throw new IllegalArgumentException("--reward-weights `" + given + "`: must be "
                    + MicroRtsVecEnv.rewardWeightsForm() + ", separated by commas", e);
        }
    }

    /**
     * The agent of {@code --resume} (moved to the canvas of {@code maps} where {@code --map} is
     * given), else a new one of {@code overrides}.
     */
    static Agent agentFor(CommandLine cl, List<GameMap> maps, List<String> overrides) {
        return cl.has("resume") ? resume(cl, maps)
                : Agent.create(AgentConfig.paperPreset(), overrides.toArray(new String[0]));
    }

    /** The agent of {@code --resume}, moved to the canvas of {@code maps} where {@code --map} is given. */
    private static Agent resume(CommandLine cl, List<GameMap> maps) {
        Path file = Path.of(cl.required("resume"));
        try {
            return Agent.load(file, resumeOverrides(cl, maps).toArray(new String[0]));
        } catch (IllegalArgumentException | jointppo.JointPpoException e) {
            if (!cl.has("map")) {
                throw new IllegalArgumentException("--resume " + cl.required("resume") + ": " + e.getMessage(), e);
            }
            if (GameMap.oneSize(maps)) {
                Agent own = onItsOwnSize(file, cl, maps.get(0));
                if (own != null) {
                    return own;
                }
            }
            String why = !GameMap.oneSize(maps) ? severalSizes(maps)
                    : "only a gridnet's run moves to another map size";
            throw new IllegalArgumentException("--resume " + cl.required("resume") + " --map " + cl.get("map", "")
                    + ": " + why + ", and from a checkpoint written at an update (" + e.getMessage() + ")", e);
        }
    }

    /**
     * The agent of {@code file} with {@code --set} alone where it already plays {@code map}'s
     * size (a network that reads one map size, the MLP or the CNN, resumed on its own map:
     * nothing to move), else null.
     */
    private static Agent onItsOwnSize(Path file, CommandLine cl, GameMap map) {
        Agent agent;
        try {
            agent = Agent.load(file, cl.overrides().toArray(new String[0]));
        } catch (IllegalArgumentException | jointppo.JointPpoException e) {
            return null;
        }
        if (agent.obsDim() == ObservationEncoder.size(map.height(), map.width())) {
            return agent;
        }
        agent.close();
        return null;
    }

    /**
     * What {@code --resume} changes: with {@code --map}, the canvas's sizes first (a gridnet moves
     * to another map size, or to several, padded; other networks only accept their own), then
     * {@code --set}.
     */
    private static List<String> resumeOverrides(CommandLine cl, List<GameMap> maps) {
        List<String> o = new ArrayList<>();
        if (cl.has("map")) {
            o.addAll(AgentConfig.mapSizes(Canvas.of(maps)));
            o.addAll(AgentConfig.padding(maps));
        }
        o.addAll(cl.overrides());
        return o;
    }

    /**
     * The agent config: the preset fitted to the canvas of {@code maps}, then the options (a
     * gridnet on maps of several sizes reads them padded), then {@code --set}.
     */
    static List<String> overrides(CommandLine cl, List<GameMap> maps, int envs) {
        Canvas canvas = Canvas.of(maps);
        List<String> o = new ArrayList<>(AgentConfig.forMap(canvas, envs));
        o.add("total_timesteps=" + cl.getLong("steps", 1_000_000));
        o.add("num_steps=" + cl.getInt("num-steps", 256));
        o.add("seed=" + cl.getLong("seed", 1));
        switch (cl.get("network", "mlp")) {
            case "mlp" -> o.add(AgentConfig.MLP);
            case "cnn" -> { }
            case "gridnet" -> {
                o.addAll(AgentConfig.gridnet(canvas));
                o.addAll(AgentConfig.padding(maps));
            }
            default -> throw new IllegalArgumentException("--network must be mlp, cnn or gridnet");
        }
        if (cl.has("loss")) {
            o.add("loss.kind=\"" + cl.get("loss", "") + "\"");
        }
        if (cl.has("w")) {
            o.add("loss.w=" + cl.get("w", ""));
        }
        if (cl.has("clip")) {
            o.add("loss.clip_coef=" + cl.get("clip", ""));
        }
        o.addAll(cl.overrides());
        return o;
    }

    /**
     * One {@code --opponent} entry: the bot, and the seat its {@code @0} or {@code @1} fixes for
     * its envs (null: {@code --seat} decides).
     */
    record Entry(Opponent opponent, Seat seat) {
        static Entry parse(String text) {
            Seat seat = text.endsWith("@0") ? Seat.PLAYER_0 : text.endsWith("@1") ? Seat.PLAYER_1 : null;
            return new Entry(Opponent.parse(seat == null ? text : text.substring(0, text.length() - 2)), seat);
        }
    }

    /**
     * {@code "coacai,randombiased@1"} dealt round-robin over {@code envs} envs, each entry parsed
     * once ({@link Opponent#parse} loads a model file) before any env starts.
     */
    static List<Entry> dealEntries(String names, int envs) {
        List<Entry> kinds = Arrays.stream(names.split(",")).map(String::trim).map(Entry::parse).toList();
        List<Entry> dealt = new ArrayList<>();
        for (int i = 0; i < envs; i++) {
            dealt.add(kinds.get(i % kinds.size()));
        }
        return dealt;
    }

    /**
     * The map of each env: the envs of each opponent go through the seats first, then through
     * the maps, so its {@code k}-th env plays map {@code (k / seats) mod maps}; an opponent with
     * {@code seats x maps} envs meets the agent on every map from every seat.
     */
    /**
     * A warning for each opponent that meets some of {@code mapsGiven} in none of its envs (it
     * needs a multiple of seats x maps envs to meet each map from each seat), else none.
     */
    static List<String> unmet(List<Opponent> opponents, List<GameMap> maps, List<GameMap> mapsGiven) {
        java.util.Map<String, java.util.Set<GameMap>> met = new java.util.LinkedHashMap<>();
        for (int i = 0; i < opponents.size(); i++) {
            met.computeIfAbsent(opponents.get(i).cliName(), k -> new java.util.HashSet<>()).add(maps.get(i));
        }
        List<String> warnings = new ArrayList<>();
        met.forEach((opponent, seen) -> {
            List<String> missing = mapsGiven.stream().filter(m -> !seen.contains(m)).map(GameMap::name).toList();
            if (!missing.isEmpty()) {
                warnings.add("warning: " + opponent + " plays no env on " + String.join(", ", missing)
                        + " (an opponent's k-th env plays map (k / seats) mod maps: give it a multiple of seats x maps envs)");
            }
        });
        return warnings;
    }

    static List<GameMap> dealMaps(List<GameMap> maps, int seats, List<Entry> entries) {
        java.util.Map<Opponent, Integer> met = new java.util.HashMap<>();
        List<GameMap> dealt = new ArrayList<>();
        for (Entry entry : entries) {
            int k = met.merge(entry.opponent(), 1, Integer::sum) - 1;
            dealt.add(maps.get(k / seats % maps.size()));
        }
        return dealt;
    }

    /**
     * The agent's seat in each env: an entry's {@code @0} or {@code @1} for its envs, else
     * {@code side}: {@code 0} or {@code 1} everywhere, or {@code both}: the envs of each opponent
     * alternate, player 0 first, so every opponent is met from both seats.
     */
    static List<Seat> dealSeats(String side, List<Entry> entries) {
        List<Seat> sides = Seat.parse(side, "--seat");
        java.util.Map<Opponent, Integer> met = new java.util.HashMap<>();
        List<Seat> seats = new ArrayList<>();
        for (Entry entry : entries) {
            seats.add(entry.seat() != null ? entry.seat()
                    : sides.get((met.merge(entry.opponent(), 1, Integer::sum) - 1) % sides.size()));
        }
        return seats;
    }
}
