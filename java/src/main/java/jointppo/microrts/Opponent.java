package jointppo.microrts;

import java.lang.reflect.Constructor;
import java.lang.reflect.InvocationTargetException;
import java.nio.file.Files;
import java.nio.file.Path;
import java.util.LinkedHashMap;
import java.util.List;
import java.util.Locale;
import java.util.Map;

import ai.core.AI;
import jointppo.JointPpoException;
import jointppo.Policy;
import rts.units.UnitTypeTable;

/**
 * A microRTS bot to train and evaluate against, named by a short name (gym-microrts 0.3.2's, e.g.
 * {@code coacai}, {@code workerrush}, {@code mixedbot}; case and punctuation ignored, a trailing
 * "ai" optional) or by its class name ({@code ai.abstraction.HeavyRush}, {@code GNS.Droplet}).
 * Built reflectively: the bot's jar (microrts.jar, Coac.jar or a competition bot's jar from
 * gym-microrts, all put in .deps/microrts by scripts/setup) must be on the class path. A path
 * ending in {@code .safetensors} names a trained model instead (a checkpoint or an exported
 * policy), played by a {@link JointPPOBot} that samples: training against a frozen earlier self,
 * or one model evaluated against another.
 */
public final class Opponent {
    /** The bots gym-microrts 0.3.2 ships, by short name (as in its {@code microrts_ai.py} where it names them). */
    private static final Map<String, String> KNOWN = new LinkedHashMap<>();

    static {
        // microRTS's own bots (microrts.jar)
        KNOWN.put("randombiased", "ai.RandomBiasedAI");
        KNOWN.put("random", "ai.RandomBiasedSingleUnitAI"); // gym-microrts' randomAI
        KNOWN.put("passive", "ai.PassiveAI");
        KNOWN.put("workerrush", "ai.abstraction.WorkerRush");
        KNOWN.put("lightrush", "ai.abstraction.LightRush");
        KNOWN.put("heavyrush", "ai.abstraction.HeavyRush");
        KNOWN.put("rangedrush", "ai.abstraction.RangedRush");
        KNOWN.put("workerrushplusplus", "ai.abstraction.WorkerRushPlusPlus");
        // The competition's partially observing rushes (they play the full game state all the same).
        KNOWN.put("poworkerrush", "ai.abstraction.partialobservability.POWorkerRush");
        KNOWN.put("polightrush", "ai.abstraction.partialobservability.POLightRush");
        KNOWN.put("workerdefense", "ai.abstraction.WorkerDefense");
        KNOWN.put("lightdefense", "ai.abstraction.LightDefense");
        KNOWN.put("heavydefense", "ai.abstraction.HeavyDefense");
        KNOWN.put("rangeddefense", "ai.abstraction.RangedDefense");
        KNOWN.put("naivemcts", "ai.mcts.naivemcts.NaiveMCTS");
        // competition bots (Coac.jar and the other jars of the gym-microrts sdist)
        KNOWN.put("coacai", "ai.coac.CoacAI");
        KNOWN.put("mixedbot", "ai.JZ.MixedBot");
        KNOWN.put("rojo", "ai.competition.rojobot.Rojo");
        KNOWN.put("izanagi", "ai.competition.IzanagiBot.Izanagi");
        KNOWN.put("tiamat", "ai.competition.tiamat.Tiamat");
        KNOWN.put("droplet", "GNS.Droplet");
        KNOWN.put("guidedrojoa3n", "ai.competition.GRojoA3N.GuidedRojoA3N");
        KNOWN.put("umsbot", "UMSBot");
    }

    public static final Opponent COACAI = parse("coacai");
    public static final Opponent RANDOM_BIASED = parse("randombiased");
    public static final Opponent PASSIVE = parse("passive");

    private final String name;
    /** What makes two opponents the same bot: its class name, or its model file. */
    private final String identity;
    private final Factory factory;

    private Opponent(String name, String identity, Factory factory) {
        this.name = name;
        this.identity = identity;
        this.factory = factory;
    }

    private interface Factory {
        AI create(UnitTypeTable utt) throws ReflectiveOperationException;
    }

    /** The short names {@link #parse} knows, in the order above. */
    public static List<String> knownNames() {
        return List.copyOf(KNOWN.keySet());
    }

    /** A fresh bot of this kind for the unit type table {@code utt}. */
    public AI create(UnitTypeTable utt) {
        try {
            return factory.create(utt);
        } catch (InvocationTargetException e) {
            throw new IllegalStateException("the bot " + name + " failed to start: " + e.getCause(), e.getCause());
        } catch (ReflectiveOperationException e) {
            throw new IllegalStateException("cannot build the bot " + name + ": " + e, e);
        }
    }

    /** The short name, or the class name for a bot given by class, or the model's path as given. */
    public String cliName() {
        return name;
    }

    /**
     * The opponent named {@code name}: a short name of {@link #knownNames}, an AI's class name, or
     * a model file ({@code .safetensors}), which must load.
     */
    public static Opponent parse(String name) {
        if (name.endsWith(".safetensors")) {
            return model(name);
        }
        String key = name.toLowerCase(Locale.ROOT).replaceAll("[^a-z0-9]", "");
        String className = KNOWN.get(key);
        String shortName = key;
        if (className == null && key.endsWith("ai")) {
            shortName = key.substring(0, key.length() - 2);
            className = KNOWN.get(shortName);
        }
        if (className == null && KNOWN.containsKey(key + "ai")) {
            shortName = key + "ai";
            className = KNOWN.get(shortName);
        }
        if (className == null) {
            shortName = name;
            className = name;
        }
        Constructor<? extends AI> constructor = constructor(name, className);
        return new Opponent(shortName, className, constructor.getParameterCount() == 1
                ? constructor::newInstance : utt -> constructor.newInstance());
    }

    /** A trained model as the opponent: refused here, by name, when its file does not load. */
    private static Opponent model(String name) {
        Path file = Path.of(name);
        if (!Files.isRegularFile(file)) {
            throw new IllegalArgumentException("opponent `" + name + "`: no such model file");
        }
        try {
            Policy.load(file).close();
        } catch (JointPpoException e) {
            throw new IllegalArgumentException("opponent `" + name + "`: not a model this bot plays: "
                    + e.getMessage(), e);
        }
        return new Opponent(name, file.toAbsolutePath().normalize().toString(),
                utt -> new JointPPOBot(utt, file, JointPPOBot.DEFAULT_TEMPERATURE));
    }

    private static Constructor<? extends AI> constructor(String name, String className) {
        Class<?> c;
        try {
            c = Class.forName(className);
        } catch (ClassNotFoundException | LinkageError e) {
            throw new IllegalArgumentException("unknown opponent `" + name + "`: neither one of " + KNOWN.keySet()
                    + " nor a class on the class path" + (className.equals(name) ? "" : " (" + className
                    + " is missing: run scripts/setup, which puts the bots' jars in .deps/microrts)"));
        }
        if (!AI.class.isAssignableFrom(c)) {
            throw new IllegalArgumentException("opponent `" + name + "`: " + className + " is not a microRTS AI");
        }
        Class<? extends AI> ai = c.asSubclass(AI.class);
        try {
            return ai.getConstructor(UnitTypeTable.class);
        } catch (NoSuchMethodException e) {
            try {
                return ai.getConstructor();
            } catch (NoSuchMethodException e2) {
                throw new IllegalArgumentException("opponent `" + name + "`: " + className
                        + " has neither a (UnitTypeTable) nor a no-argument constructor");
            }
        }
    }

    @Override
    public boolean equals(Object o) {
        return o instanceof Opponent other && other.identity.equals(identity);
    }

    @Override
    public int hashCode() {
        return identity.hashCode();
    }

    @Override
    public String toString() {
        return name;
    }
}
