package jointppo.microrts;

import java.util.ArrayList;
import java.util.LinkedHashMap;
import java.util.List;
import java.util.Map;
import java.util.Set;

/** {@code --name value} options of the mains; unknown names and missing values are errors. */
final class CommandLine {
    private final Map<String, String> values = new LinkedHashMap<>();
    private final List<String> repeated = new ArrayList<>();
    private final String[] original;

    /** {@code known} names take a value; {@code flags} take none; {@code --set} may repeat. */
    CommandLine(String[] args, Set<String> known, Set<String> flags) {
        this.original = args.clone();
        for (int i = 0; i < args.length; i++) {
            String a = args[i];
            if (!a.startsWith("--")) {
                throw new IllegalArgumentException("unexpected argument `" + a + "`");
            }
            String name = a.substring(2);
            if (flags.contains(name)) {
                values.put(name, "true");
            } else if (known.contains(name) || name.equals("set")) {
                if (i + 1 >= args.length) {
                    throw new IllegalArgumentException("--" + name + " needs a value");
                }
                if (name.equals("set")) {
                    repeated.add(args[++i]);
                } else {
                    values.put(name, args[++i]);
                }
            } else {
                throw new IllegalArgumentException("unknown option --" + name + "; known: " + known + " " + flags);
            }
        }
    }

    String get(String name, String fallback) {
        return values.getOrDefault(name, fallback);
    }

    String required(String name) {
        String v = values.get(name);
        if (v == null) {
            throw new IllegalArgumentException("--" + name + " is required");
        }
        return v;
    }

    boolean has(String name) {
        return values.containsKey(name);
    }

    long getLong(String name, long fallback) {
        return parsed(name, fallback, Long::parseLong, "an integer");
    }

    float getFloat(String name, float fallback) {
        return parsed(name, fallback, Float::parseFloat, "a number");
    }

    /** {@code --name}'s value read by {@code parse}, else {@code fallback}; a bad one names what it must be. */
    private <T> T parsed(String name, T fallback, java.util.function.Function<String, T> parse, String kind) {
        String v = values.get(name);
        try {
            return v == null ? fallback : parse.apply(v);
        } catch (NumberFormatException e) {
            throw new IllegalArgumentException("--" + name + " must be " + kind + ", got `" + v + "`");
        }
    }

    int getInt(String name, int fallback) {
        return Math.toIntExact(getLong(name, fallback));
    }

    /** The arguments as given. */
    List<String> original() {
        return List.of(original);
    }

    /** The {@code --set key.path=value} config overrides, in order. */
    List<String> overrides() {
        return repeated;
    }

    /** Runs a main body, printing a bad-argument message and exiting 2 instead of a trace. */
    static void run(String usage, ThrowingRunnable body) throws Exception {
        try {
            body.run();
        } catch (IllegalArgumentException e) {
            System.err.println("error: " + e.getMessage());
            System.err.println(usage);
            System.exit(2);
        }
    }

    interface ThrowingRunnable {
        void run() throws Exception;
    }
}
