package jointppo.microrts;

import java.io.IOException;
import java.io.InputStream;
import java.io.UncheckedIOException;
import java.nio.file.Files;
import java.nio.file.Path;
import java.nio.file.StandardCopyOption;
import java.util.ArrayList;
import java.util.Arrays;
import java.util.HashMap;
import java.util.List;
import java.util.Map;
import java.util.Optional;
import java.util.Set;

import ai.core.AI;
import ai.core.ParameterSpecification;
import jointppo.Action;
import jointppo.BuildTree;
import jointppo.Policy;
import rts.GameState;
import rts.PhysicalGameState;
import rts.PlayerAction;
import rts.ResourceUsage;
import rts.UnitAction;
import rts.units.Unit;
import rts.units.UnitTypeTable;
import util.Pair;

/**
 * A microRTS bot that plays a trained jointppo policy (a policy file from {@code jointppo export}
 * or a checkpoint) through the play-only runtime ({@link Policy}, no libtorch): every cycle it
 * issues one action per free unit,
 * choosing them one after another exactly as Gym-microRTS 0.3.2 presents them to the agent in
 * training (the first unit sees the game state; each later one sees the state one cycle after
 * the actions chosen so far, the opponent idle, as {@code JNIClient.simulateStep} shows it).
 * It plays either seat: player 1 sees the board turned as in training ({@link Seat}). A
 * gridnet model ({@code Train --network gridnet}) plays any map size; on a map size another
 * model was not trained on, the bot plays the size-free fallback gridnet it ships
 * ({@link #FALLBACK_MODEL}); a bot built by name plays, on a map one of its {@link Specialists}
 * was trained for, that specialist. It says which model plays in its log, once per game.
 *
 * <p>Built reflectively by tournaments with {@code (UnitTypeTable)}: the model then comes from
 * the system property {@code jointppo.bot.checkpoint}, else the model inside the bot jar
 * ({@value #DEFAULT_MODEL_RESOURCE}, which {@code scripts/package bot} puts there), else the
 * committed 10x10 model of this checkout; it samples at the temperature of the system property
 * {@code jointppo.bot.temperature}, else {@value #DEFAULT_TEMPERATURE} (see {@link #DEFAULT_TEMPERATURE}),
 * and breaks stalls as the property {@code jointppo.bot.stall} says ({@link StallBreak#parse}),
 * else as {@link StallBreak#DEFAULT}: every bot does, unless given {@link StallBreak#OFF}.
 */
public class JointPPOBot extends AI {
    public static final String CHECKPOINT_PROPERTY = "jointppo.bot.checkpoint";
    public static final String DEFAULT_MODEL_RESOURCE = "/jointppo/microrts/default-model.safetensors";
    public static final String DEFAULT_MODEL = "models/microrts-10x10-coacai.safetensors";
    /**
     * The size-free model (a gridnet) a bot plays a map with when its own model cannot play that
     * map's size: inside the bot jar, else this checkout's.
     */
    public static final String FALLBACK_MODEL_RESOURCE = "/jointppo/microrts/fallback-model.safetensors";
    public static final String FALLBACK_MODEL = "models/microrts-gridnet-10x10.safetensors";
    public static final String TEMPERATURE_PROPERTY = "jointppo.bot.temperature";
    public static final String STALL_PROPERTY = "jointppo.bot.stall";
    /**
     * How long one {@code getAction} may spend on one forward pass per unit: where the next pass
     * would end past it (judged by the last pass's time), the units not chosen yet all choose
     * from one pass on the state as it stands (each under its own mask), so a cycle with many
     * units on a large map stays within the competition's limits. The system property
     * {@code jointppo.bot.budget-ms} changes it.
     */
    public static final double DEFAULT_BUDGET_MS = 10;
    public static final String BUDGET_PROPERTY = "jointppo.bot.budget-ms";
    /**
     * The temperature a bot built by name samples at (and {@code Evaluate}'s default). The policy
     * was trained at 1, where a fifth to a third of its games as player 1 against the worker
     * rushes slip away in exchanges a sharper choice wins: on screening games (models/README.md,
     * "The bot's temperature") 0.2 won 93-99% of them as player 1 where 1 won 67-79%, and lost
     * nothing against the other bots. Not 0: greedy play against a deterministic bot is one game
     * replayed, a single line an opponent can learn to beat.
     */
    public static final float DEFAULT_TEMPERATURE = 0.2f;

    /** The jar's models, copied out once per JVM (the runtime loads files), by resource. */
    private static final Map<String, Path> EXTRACTED = new HashMap<>();

    private final UnitTypeTable utt;
    private final Path checkpoint;
    /** 0: the most likely actions; otherwise what sampling divides the logits by. */
    private final float temperature;
    private final StallBreak stall;
    private final StallBreak.Watch stallWatch;
    private final Policy policy;
    /** Models for the maps they were trained on, played there in place of {@link #policy}. */
    private final Specialists specialists;
    /** The specialists' policies loaded so far, by model file name (and moved to a map size, by both). */
    private final Map<String, Policy> specialistPolicies = new HashMap<>();
    /** The map (the game's board object) {@link #specialist} was looked up for. */
    private PhysicalGameState lookedUp;
    /** The specialist playing the game on {@link #lookedUp}, if there is one. */
    private Optional<Specialists.Specialist> specialist = Optional.empty();
    /** The temperature of the model playing: a specialist's own, else {@link #temperature}. */
    private float playing;
    /** The seed of {@link #seed}, which a specialist loaded later starts from too. */
    private long seed;
    /** A gridnet for the map size being played, where that is not {@link #policy}'s own. */
    private Policy resized;
    /** The model {@link #resized} is of: {@link #checkpoint}, or the fallback model. */
    private Path resizedFrom;
    /** The size-free fallback ({@link #FALLBACK_MODEL}), loaded the first time it is needed. */
    private Policy fallback;
    /** The model choice last written to the log, so that each game says it once. */
    private String announced;
    private final int maxAttackRadius;
    /** See {@link #DEFAULT_BUDGET_MS}. */
    private final long budgetNanos = (long) (budgetMs() * 1e6);
    /** What the last forward pass took (a pass that would end past the budget is not started). */
    private long passNanos;

    /**
     * The bot as tournaments build it: the shipped model, its fallback and its specialists (each
     * at its own temperature, unless the system property sets one for all).
     */
    public JointPPOBot(UnitTypeTable utt) {
        this(utt, defaultModel(), defaultTemperature(), defaultStallBreak(),
                Specialists.shipped(temperatureProperty() != null));
    }

    /**
     * Plays {@code model} (a policy file or a checkpoint); {@code greedy} takes the most likely
     * action, else samples as trained (temperature 1).
     */
    public JointPPOBot(UnitTypeTable utt, Path model, boolean greedy) {
        this(utt, model, greedy ? 0f : 1f);
    }

    /**
     * Plays {@code model} sampling at {@code temperature} (1: as trained; below 1 sharper; 0: the
     * most likely action), breaking stalls as {@link StallBreak#DEFAULT}.
     */
    public JointPPOBot(UnitTypeTable utt, Path model, float temperature) {
        this(utt, model, temperature, StallBreak.DEFAULT);
    }

    /** Plays {@code model} sampling at {@code temperature}, breaking stalls as {@code stall} says. */
    public JointPPOBot(UnitTypeTable utt, Path model, float temperature, StallBreak stall) {
        this(utt, model, temperature, stall, Specialists.NONE);
    }

    /** As above, playing {@code specialists} on the maps they were trained for. */
    public JointPPOBot(UnitTypeTable utt, Path model, float temperature, StallBreak stall, Specialists specialists) {
        checkTemperature(temperature);
        this.utt = utt;
        this.checkpoint = model;
        this.temperature = temperature;
        this.playing = temperature;
        this.stall = stall;
        this.stallWatch = stall.watch();
        this.policy = Policy.load(model);
        this.specialists = specialists;
        this.maxAttackRadius = utt.getMaxAttackRange() * 2 + 1;
    }

    /** Restarts the random stream the bot samples from (seed 0 after loading): same seed, same games. */
    public void seed(long seed) {
        this.seed = seed;
        policy.seed(seed);
        if (resized != null) {
            resized.seed(seed);
        }
        specialistPolicies.values().forEach(p -> p.seed(seed));
    }

    /** Refuses what is not a temperature to sample at: 0 (the most likely actions), or 1e-4 to 1e4. */
    static void checkTemperature(float temperature) {
        if (!(temperature == 0 || (temperature >= 1e-4f && temperature <= 1e4f))) {
            throw new IllegalArgumentException(
                    "temperature must be 0 (the most likely actions) or between 1e-4 and 1e4, got " + temperature);
        }
    }

    /** The temperature system property, null where it is not set. */
    private static String temperatureProperty() {
        String property = System.getProperty(TEMPERATURE_PROPERTY);
        return property == null || property.isBlank() ? null : property;
    }

    /** The temperature of a bot built by name: the system property, else {@link #DEFAULT_TEMPERATURE}. */
    static float defaultTemperature() {
        String property = temperatureProperty();
        if (property == null) {
            return DEFAULT_TEMPERATURE;
        }
        try {
            return Float.parseFloat(property.trim());
        } catch (NumberFormatException e) {
            throw new IllegalArgumentException("-D" + TEMPERATURE_PROPERTY + " must be a number, got `" + property + "`");
        }
    }

    /** The per-cycle budget of one pass per unit: the property, else {@link #DEFAULT_BUDGET_MS}. */
    static double budgetMs() {
        String property = System.getProperty(BUDGET_PROPERTY);
        if (property == null || property.isBlank()) {
            return DEFAULT_BUDGET_MS;
        }
        try {
            double ms = Double.parseDouble(property.trim());
            if (ms >= 0 && Double.isFinite(ms)) {
                return ms;
            }
        } catch (NumberFormatException e) {
            // Refused below, with the property's name.
        }
        throw new IllegalArgumentException("-D" + BUDGET_PROPERTY + " must be a number of milliseconds >= 0, got `"
                + property + "`");
    }

    /** How a bot built by name breaks stalls: the property, else {@link StallBreak#DEFAULT}. */
    static StallBreak defaultStallBreak() {
        String property = System.getProperty(STALL_PROPERTY);
        return property == null || property.isBlank() ? StallBreak.DEFAULT
                : StallBreak.parse(property, "-D" + STALL_PROPERTY);
    }

    /** The model a bot built by name plays: the property, else the jar's model, else the checkout's. */
    static Path defaultModel() {
        String property = System.getProperty(CHECKPOINT_PROPERTY);
        if (property != null && !property.isBlank()) {
            return Path.of(property);
        }
        return shipped(DEFAULT_MODEL_RESOURCE, DEFAULT_MODEL)
                .orElseThrow(() -> new IllegalStateException("no model for JointPPOBot: set -D" + CHECKPOINT_PROPERTY
                        + "=FILE (a policy file from `jointppo export`, or a checkpoint), or use the bot jar"
                        + " (scripts/package bot), which holds one"));
    }

    /** A model the bot ships: the jar's {@code resource} (copied out once), else the checkout's {@code file}. */
    static synchronized Optional<Path> shipped(String resource, String file) {
        if (!EXTRACTED.containsKey(resource)) {
            try (InputStream in = JointPPOBot.class.getResourceAsStream(resource)) {
                if (in != null) {
                    // Under the resource's own name, which the log then shows.
                    Path dir = Files.createTempDirectory("jointppo-bot-");
                    dir.toFile().deleteOnExit();
                    Path copy = dir.resolve(Path.of(resource).getFileName().toString());
                    copy.toFile().deleteOnExit();
                    Files.copy(in, copy, StandardCopyOption.REPLACE_EXISTING);
                    EXTRACTED.put(resource, copy);
                }
            } catch (IOException e) {
                throw new UncheckedIOException("cannot copy the bot jar's model out: " + e.getMessage(), e);
            }
        }
        Path extracted = EXTRACTED.get(resource);
        if (extracted != null) {
            return Optional.of(extracted);
        }
        return BuildTree.root().map(root -> root.resolve(file)).filter(Files::isRegularFile);
    }

    @Override
    public PlayerAction getAction(int player, GameState gs) throws Exception {
        Seat seat = Seat.of(player);
        int w = gs.getPhysicalGameState().getWidth();
        int h = gs.getPhysicalGameState().getHeight();
        int cells = w * h;
        Canvas canvas = new Canvas(h, w);
        Policy acting = policyFor(gs.getPhysicalGameState());
        float t = stallWatch.stalled(gs) ? stall.temperature() : playing;
        if (t > 0) {
            acting.setTemperature(t);
        }
        int obsDim = acting.obsDim();
        Set<Unit> free = ActionMasks.freeUnits(gs, player);
        List<int[]> chosen = new ArrayList<>();
        float[] obs = new float[obsDim];
        int maskLen = acting.maskLen();
        boolean[] masks = new boolean[maskLen];
        long start = System.nanoTime();
        while (!free.isEmpty()) {
            GameState seen = chosen.isEmpty() ? gs : afterOneCycle(gs, chosen, player);
            ObservationEncoder.encode(seen.getMatrixObservation(player), seat, canvas, obs, 0);
            int[] freeCells = ActionMasks.cellsOf(free, w);
            int[][] unitMasks = ActionMasks.unitMasks(free, gs, utt, maxAttackRadius);
            if (free.size() > 1 && System.nanoTime() - start + passNanos > budgetNanos) {
                // Out of time: every unit left chooses from one pass, each under a mask of its own.
                boolean[] each = new boolean[free.size() * maskLen];
                for (int i = 0; i < freeCells.length; i++) {
                    ActionMasks.write(each, i * maskLen, canvas, h, w, new int[] {freeCells[i]},
                            new int[][] {unitMasks[i]}, seat);
                }
                Action a = acting.actEachMask(obs, each, t == 0);
                for (int i = 0; i < freeCells.length; i++) {
                    chosen.add(chosenAction(a, i, seat, cells));
                }
                break;
            }
            ActionMasks.write(masks, 0, canvas, h, w, freeCells, unitMasks, seat);
            long passStart = System.nanoTime();
            Action a = t == 0 ? acting.actGreedy(obs, masks) : acting.act(obs, masks);
            passNanos = System.nanoTime() - passStart;
            int[] action = chosenAction(a, 0, seat, cells);
            chosen.add(action);
            int cell = action[0];
            free.removeIf(u -> u.getY() * w + u.getX() == cell);
        }
        return playerAction(gs, chosen, player);
    }

    /** Row {@code row} of {@code a} as a unit action on the board as it is (not as {@code seat} sees it). */
    private static int[] chosenAction(Action a, int row, Seat seat, int cells) {
        int[] action = new int[MicroRtsVecEnv.SUB_ACTIONS];
        for (int j = 0; j < action.length; j++) {
            action[j] = a.choice(row, j);
        }
        seat.turnAction(action, cells);
        return action;
    }

    /**
     * Readies the bot for {@code height x width} maps before its first game (a gridnet's weights
     * for that size, its own or the fallback's), refusing there, with the reason, a size no model
     * it has can play; without it the first {@code getAction} on such a map does both.
     */
    public void prepareFor(int height, int width) {
        policyFor(height, width);
    }

    /**
     * Chooses and loads the model for the game on {@code gs} before it starts (a tournament that
     * allows pre-game analysis calls this with its time budget; a specialist's file takes a few
     * hundred milliseconds to load), so that the first {@code getAction} only plays.
     */
    @Override
    public void preGameAnalysis(GameState gs, long milliseconds) {
        policyFor(gs.getPhysicalGameState());
    }

    /**
     * The policy for the map of {@code pgs}: its specialist where there is one (looked up once per
     * game, by the board object; a partially observable game, which hides the other side's base,
     * finds none), else {@link #policyFor(int, int)} by size.
     */
    private Policy policyFor(PhysicalGameState pgs) {
        if (pgs != lookedUp && !specialists.isEmpty()) {
            lookedUp = pgs;
            specialist = specialists.forMap(MapFingerprint.of(pgs));
        }
        int h = pgs.getHeight();
        int w = pgs.getWidth();
        if (specialist.isPresent()) {
            Specialists.Specialist s = specialist.get();
            Policy p = specialistFor(s, h, w);
            if (p != null) {
                playing = s.temperature().orElse(temperature);
                announce(w + "x" + h + " with " + s.model() + " (the specialist for " + s.map()
                        + s.temperature().map(t -> ", at temperature " + t).orElse("") + ")");
                return p;
            }
        }
        playing = temperature;
        return policyFor(h, w);
    }

    /**
     * Specialist {@code s} for an {@code h x w} map: as loaded where that is its own size, else
     * (a gridnet trained on the canvas of several maps) its weights for this size; null where it
     * plays neither. Kept by model and size.
     */
    private Policy specialistFor(Specialists.Specialist s, int h, int w) {
        Policy loaded = specialistPolicies.computeIfAbsent(s.model(), m -> {
            Policy p = Policy.load(Specialists.modelFile(s));
            p.seed(seed);
            return p;
        });
        if (loaded.obsDim() == ObservationEncoder.size(h, w)) {
            return loaded;
        }
        return specialistPolicies.computeIfAbsent(s.model() + " at " + w + "x" + h, k -> {
            try {
                Policy p = loaded.forMap(h, w);
                p.seed(seed);
                return p;
            } catch (IllegalArgumentException notSizeFree) {
                return null;
            }
        });
    }

    /**
     * The policy for an {@code h x w} map: the loaded one on its own map size; else (a gridnet)
     * the same weights for this size; else the size-free fallback model ({@link #FALLBACK_MODEL})
     * for this size. Kept for the next call; the choice is logged once per game.
     */
    private Policy policyFor(int h, int w) {
        if (policy.obsDim() == ObservationEncoder.size(h, w)) {
            announce(w + "x" + h + " with " + checkpoint.getFileName() + " (its own map size)");
            return policy;
        }
        if (resized == null || resized.obsDim() != ObservationEncoder.size(h, w)) {
            Policy next;
            try {
                next = policy.forMap(h, w);
                resizedFrom = checkpoint;
            } catch (IllegalArgumentException notSizeFree) {
                Policy base = fallback(h, w, notSizeFree);
                next = base.forMap(h, w);
                resizedFrom = Path.of(FALLBACK_MODEL);
            }
            if (resized != null) {
                resized.close();
            }
            resized = next;
        }
        announce(w + "x" + h + " with " + resizedFrom.getFileName()
                + (resizedFrom == checkpoint ? " (a gridnet, moved to this size)" : " (the size-free fallback: "
                        + checkpoint.getFileName() + " plays only its own map size)"));
        return resized;
    }

    /** The fallback model, loaded once; refused with why where the bot ships none. */
    private Policy fallback(int h, int w, IllegalArgumentException why) {
        if (fallback == null) {
            Path file = shipped(FALLBACK_MODEL_RESOURCE, FALLBACK_MODEL)
                    .orElseThrow(() -> new IllegalArgumentException("checkpoint " + checkpoint
                            + " was trained on another map size and cannot play " + w + "x" + h + " (" + why.getMessage()
                            + "), and no size-free fallback model is here (the bot jar holds one)", why));
            fallback = Policy.load(file);
        }
        return fallback;
    }

    /** The temperature the model playing the game samples at (a specialist's own, else the bot's). */
    float playingTemperature() {
        return playing;
    }

    /** The model choice of the game being played, as the log gave it (null before its first cycle). */
    String choice() {
        return announced;
    }

    /** Writes which model plays the game to the log, once per game. */
    private void announce(String choice) {
        if (!choice.equals(announced)) {
            announced = choice;
            System.err.println("JointPPOBot: playing " + choice);
        }
    }

    /**
     * The chosen actions as one player action that microRTS executes whole (see {@link #consistent}).
     */
    private PlayerAction playerAction(GameState gs, List<int[]> chosen, int player) {
        return consistent(PlayerAction.fromActionArrays(chosen.toArray(new int[0][]), gs, utt, player,
                maxAttackRadius).m_a, gs, player);
    }

    /**
     * {@code decoded} without the actions whose cells or resources an earlier one of them, or a
     * unit busy since an earlier cycle, already claims (the masks come from the state before any
     * of this cycle's choices): such a unit does nothing this cycle, where microRTS would drop the
     * action with an "Inconsistent actions were executed!" report.
     */
    static PlayerAction consistent(PlayerAction decoded, GameState gs, int player) {
        PlayerAction pa = new PlayerAction();
        ResourceUsage claimed = gs.getResourceUsage().clone();
        ResourceUsage mine = new ResourceUsage();
        for (Pair<Unit, UnitAction> ua : decoded.getActions()) {
            ResourceUsage needs = ua.m_b.resourceUsage(ua.m_a, gs.getPhysicalGameState());
            if (needs.consistentWith(claimed, gs)) {
                claimed.merge(needs);
                mine.merge(needs);
                pa.addUnitAction(ua.m_a, ua.m_b);
            }
        }
        pa.setResourceUsage(mine);
        pa.fillWithNones(gs, player, 1);
        return pa;
    }

    /** The state one cycle after {@code chosen}, the opponent doing nothing new. */
    private GameState afterOneCycle(GameState gs, List<int[]> chosen, int player) {
        GameState next = gs.clone();
        PlayerAction idle = new PlayerAction();
        idle.fillWithNones(next, 1 - player, 0);
        next.issueSafe(playerAction(next, chosen, player));
        next.issueSafe(idle);
        next.cycle();
        return next;
    }

    @Override
    public void reset() {
        // Nothing else carries over between games: each cycle is decided from the state alone.
        stallWatch.reset();
        announced = null;
    }

    @Override
    public AI clone() {
        return new JointPPOBot(utt, checkpoint, temperature, stall, specialists);
    }

    @Override
    public List<ParameterSpecification> getParameters() {
        return Arrays.asList(
                new ParameterSpecification("Checkpoint", String.class, checkpoint.toString()),
                new ParameterSpecification("Temperature", float.class, temperature),
                new ParameterSpecification("StallBreak", String.class, stall.text()));
    }

    /** Frees the native policy now; otherwise that waits until the bot is garbage (microRTS never closes bots). */
    public void close() {
        policy.close();
        for (Policy p : new Policy[] {resized, fallback}) {
            if (p != null) {
                p.close();
            }
        }
        specialistPolicies.values().forEach(Policy::close);
    }

    @Override
    public String toString() {
        String play = (temperature == 0 ? "greedy" : temperature == 1 ? "sampling" : "sampling at temperature " + temperature)
                + (stall.cycles() == 0 ? "" : ", stalls broken at " + stall.text());
        return "JointPPOBot(" + checkpoint.getFileName() + ", " + play + ")";
    }
}
