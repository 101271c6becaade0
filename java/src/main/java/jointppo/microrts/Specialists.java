package jointppo.microrts;

import java.io.IOException;
import java.io.InputStream;
import java.io.UncheckedIOException;
import java.nio.charset.StandardCharsets;
import java.nio.file.Files;
import java.nio.file.Path;
import java.util.LinkedHashMap;
import java.util.Map;
import java.util.Optional;
import java.util.Set;

import jointppo.BuildTree;
import rts.PhysicalGameState;
import rts.units.UnitTypeTable;

/**
 * The models the bot plays on the maps they were trained for, found by {@link MapFingerprint}
 * (microRTS never tells a bot which map it is on). The index, {@value #INDEX} in this checkout
 * and {@value #INDEX_RESOURCE} in the bot jar, has one line per model:
 * {@code FINGERPRINT MODEL_FILE MAP_NAME [temperature=T]} (the file in {@code models/}, or in the
 * jar under {@value #MODEL_RESOURCES}; T the temperature the model samples at on that map, chosen
 * on screening games, else the bot's); {@code #} starts a comment. {@code java/run Specialists
 * --map MAP --model FILE} prints a map's line.
 */
public final class Specialists {
    public static final String INDEX = "models/specialists.txt";
    public static final String INDEX_RESOURCE = "/jointppo/microrts/specialists.txt";
    public static final String MODEL_RESOURCES = "/jointppo/microrts/specialists/";
    /** No specialists: a bot given one model plays that model (or its fallback) everywhere. */
    public static final Specialists NONE = new Specialists(Map.of());

    /** One model, the map it was trained for, and the temperature it plays there at (else the bot's). */
    public record Specialist(String fingerprint, String model, String map, Optional<Float> temperature) {}

    private static final String TEMPERATURE = "temperature=";

    private final Map<String, Specialist> byFingerprint;

    private Specialists(Map<String, Specialist> byFingerprint) {
        this.byFingerprint = byFingerprint;
    }

    /** The index's lines; a malformed one, or a map listed twice, is refused naming {@code source} and the line. */
    public static Specialists parse(String text, String source) {
        Map<String, Specialist> entries = new LinkedHashMap<>();
        String[] lines = text.split("\n", -1);
        for (int i = 0; i < lines.length; i++) {
            String line = lines[i].replaceFirst("#.*", "").trim();
            if (line.isEmpty()) {
                continue;
            }
            String[] fields = line.split("\\s+");
            String where = source + " line " + (i + 1);
            if (fields.length < 3 || fields.length > 4 || !fields[0].matches("\\d+x\\d+-[0-9a-f]{12}")
                    || !fields[1].endsWith(".safetensors") || fields[1].contains("/")
                    || (fields.length == 4 && !fields[3].startsWith(TEMPERATURE))) {
                throw new IllegalArgumentException(where + ": expected `FINGERPRINT MODEL.safetensors MAP_NAME"
                        + " [temperature=T]` (a fingerprint like 8x8-0123456789ab, a file name in models/), got `"
                        + line + "`");
            }
            Optional<Float> temperature = fields.length == 4
                    ? Optional.of(temperature(fields[3].substring(TEMPERATURE.length()), where))
                    : Optional.empty();
            Specialist s = new Specialist(fields[0], fields[1], fields[2], temperature);
            Specialist before = entries.put(s.fingerprint(), s);
            if (before != null) {
                throw new IllegalArgumentException(where + ": map " + s.map() + " (" + s.fingerprint()
                        + ") already has a specialist, " + before.model());
            }
        }
        return new Specialists(Map.copyOf(entries));
    }

    /** A specialist's temperature: a number {@link JointPPOBot} samples at (0, or 1e-4 to 1e4). */
    private static float temperature(String text, String where) {
        float t;
        try {
            t = Float.parseFloat(text);
        } catch (NumberFormatException e) {
            throw new IllegalArgumentException(where + ": temperature=" + text + " is not a number");
        }
        try {
            JointPPOBot.checkTemperature(t);
        } catch (IllegalArgumentException e) {
            throw new IllegalArgumentException(where + ": " + e.getMessage());
        }
        return t;
    }

    /** The same specialists, each playing at the bot's temperature (one set for every model). */
    public Specialists withoutTemperatures() {
        Map<String, Specialist> entries = new LinkedHashMap<>();
        byFingerprint.forEach((f, s) -> entries.put(f, new Specialist(f, s.model(), s.map(), Optional.empty())));
        return new Specialists(Map.copyOf(entries));
    }

    /**
     * {@link #shipped()}, its models each at its own temperature, or all at the bot's where
     * {@code oneTemperature} (a temperature was set for every model).
     */
    public static Specialists shipped(boolean oneTemperature) {
        Specialists index = shipped();
        return oneTemperature ? index.withoutTemperatures() : index;
    }

    /** The bot jar's index, else this checkout's, else none. */
    public static Specialists shipped() {
        try (InputStream in = Specialists.class.getResourceAsStream(INDEX_RESOURCE)) {
            if (in != null) {
                return parse(new String(in.readAllBytes(), StandardCharsets.UTF_8), "the bot jar's " + INDEX_RESOURCE);
            }
            Optional<Path> file = BuildTree.root().map(root -> root.resolve(INDEX)).filter(Files::isRegularFile);
            return file.isPresent() ? parse(Files.readString(file.get()), file.get().toString()) : NONE;
        } catch (IOException e) {
            throw new UncheckedIOException("cannot read the specialists' index: " + e.getMessage(), e);
        }
    }

    /** The specialist for the map with this fingerprint, if there is one. */
    public Optional<Specialist> forMap(String fingerprint) {
        return Optional.ofNullable(byFingerprint.get(fingerprint));
    }

    public boolean isEmpty() {
        return byFingerprint.isEmpty();
    }

    /** The specialist's model file: the jar's copy, else this checkout's; refused where neither is. */
    static Path modelFile(Specialist s) {
        return JointPPOBot.shipped(MODEL_RESOURCES + s.model(), "models/" + s.model())
                .orElseThrow(() -> new IllegalStateException("the specialist for " + s.map() + ", " + s.model()
                        + ", is in the index but neither in the bot jar nor in models/"));
    }

    static final String USAGE =
            "usage: Specialists --map MAP --model FILE.safetensors [--temperature T]   (prints the index line)";

    public static void main(String[] args) throws Exception {
        CommandLine.run(USAGE, () -> {
            CommandLine cl = new CommandLine(args, Set.of("map", "model", "temperature"), Set.of());
            GameMap map = GameMap.parse(cl.required("map"));
            String model = Path.of(cl.required("model")).getFileName().toString();
            PhysicalGameState pgs = PhysicalGameState.load(MicrortsHome.locate().resolve(map.path()).toString(),
                    new UnitTypeTable());
            String temperature = cl.has("temperature") ? " " + TEMPERATURE + cl.required("temperature") : "";
            String line = MapFingerprint.of(pgs) + " " + model + " " + map.name() + temperature;
            parse(line, "the new line");
            System.out.println(line);
        });
    }
}
