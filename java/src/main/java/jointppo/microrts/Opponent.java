package jointppo.microrts;

import java.lang.reflect.Constructor;
import java.lang.reflect.InvocationTargetException;
import java.util.LinkedHashMap;
import java.util.List;
import java.util.Locale;
import java.util.Map;

import ai.core.AI;
import rts.units.UnitTypeTable;

/**
 * A microRTS bot to train and evaluate against, named by a short name (gym-microrts 0.3.2's, e.g.
 * {@code coacai}, {@code workerrush}, {@code mixedbot}; case and punctuation ignored, a trailing
 * "ai" optional) or by its class name ({@code ai.abstraction.HeavyRush}, {@code GNS.Droplet}).
 * Built reflectively: the bot's jar (microrts.jar, Coac.jar or a competition bot's jar from
 * gym-microrts, all put in .deps/microrts by scripts/setup) must be on the class path.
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
    private final Constructor<? extends AI> constructor;
    private final boolean takesUnitTypes;

    private Opponent(String name, Constructor<? extends AI> constructor) {
        this.name = name;
        this.constructor = constructor;
        this.takesUnitTypes = constructor.getParameterCount() == 1;
    }

    /** The short names {@link #parse} knows, in the order above. */
    public static List<String> knownNames() {
        return List.copyOf(KNOWN.keySet());
    }

    /** A fresh bot of this kind for the unit type table {@code utt}. */
    public AI create(UnitTypeTable utt) {
        try {
            return takesUnitTypes ? constructor.newInstance(utt) : constructor.newInstance();
        } catch (InvocationTargetException e) {
            throw new IllegalStateException("the bot " + name + " failed to start: " + e.getCause(), e.getCause());
        } catch (ReflectiveOperationException e) {
            throw new IllegalStateException("cannot build the bot " + name + ": " + e, e);
        }
    }

    /** The short name, or the class name for a bot given by class. */
    public String cliName() {
        return name;
    }

    /** The opponent named {@code name}: a short name of {@link #knownNames} or an AI's class name. */
    public static Opponent parse(String name) {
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
        return new Opponent(shortName, constructor(name, className));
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
        return o instanceof Opponent other && other.constructor.equals(constructor);
    }

    @Override
    public int hashCode() {
        return constructor.hashCode();
    }

    @Override
    public String toString() {
        return name;
    }
}
