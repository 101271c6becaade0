package jointppo;

import java.io.IOException;
import java.io.InputStream;
import java.io.OutputStream;
import java.nio.charset.StandardCharsets;
import java.nio.file.AtomicMoveNotSupportedException;
import java.nio.file.Files;
import java.nio.file.Path;
import java.nio.file.StandardCopyOption;
import java.security.DigestOutputStream;
import java.security.MessageDigest;
import java.security.NoSuchAlgorithmException;
import java.util.ArrayList;
import java.util.HexFormat;
import java.util.List;
import java.util.Locale;

/**
 * Loads a native library of jointppo once: {@link #JNI} (libjointppo_jni.so, behind
 * {@link Native}) or {@link #POLICY} (libjointppo_policy_jni.so, the play-only runtime, behind
 * {@link PolicyNative}). The first of these that gives one is loaded:
 *
 * <ol>
 *   <li>the file named by the library's system property ({@code jointppo.library.path},
 *       {@code jointppo.policy.library.path}); set but not a file is an error;
 *   <li>the natives on the class path (the natives jar, the bot jar): the resources
 *       {@code jointppo/native/linux-x86_64/LIB.files} (lines {@code "sha256  file"}, the
 *       library last) and the files it names, extracted once per user into
 *       {@code ${jointppo.native.cache}} (default {@code $XDG_CACHE_HOME/jointppo/native}, else
 *       {@code ~/.cache/jointppo/native}) {@code /SHA256-OF-THE-INDEX/}: each file written to a
 *       temporary name, its checksum verified, then renamed into place (atomic, so processes
 *       extracting at once do not see half-written files), a {@code .complete} marker last;
 *   <li>{@code System.loadLibrary} (the {@code java.library.path});
 *   <li>the cargo build output of the checkout these classes were compiled in
 *       ({@code target/release/LIB}).
 * </ol>
 *
 * If none does, an UnsatisfiedLinkError says what was tried. A further library is one more
 * constant here.
 */
final class NativeLibrary {
    /** The system property of {@link #JNI}'s path. */
    static final String PROPERTY = "jointppo.library.path";
    /** The system property of {@link #POLICY}'s path. */
    static final String POLICY_PROPERTY = "jointppo.policy.library.path";
    /** libjointppo_jni.so: the full library (training, libtorch), behind {@link Native}. */
    static final NativeLibrary JNI =
            new NativeLibrary("jointppo_jni", PROPERTY, "jointppo-jni");
    /** libjointppo_policy_jni.so: the play-only runtime (no libtorch), behind {@link PolicyNative}. */
    static final NativeLibrary POLICY =
            new NativeLibrary("jointppo_policy_jni", POLICY_PROPERTY, "jointppo-policy-jni");

    static final String CACHE_PROPERTY = "jointppo.native.cache";
    static final String RESOURCES = "/jointppo/native/linux-x86_64/";

    private final String name;
    private final String property;
    private final String cargoPackage;
    private boolean loaded;

    /** Package-private for tests, which need an instance not yet loaded; use JNI and POLICY. */
    NativeLibrary(String name, String property, String cargoPackage) {
        this.name = name;
        this.property = property;
        this.cargoPackage = cargoPackage;
    }

    /** lib{name}.so */
    String fileName() {
        return System.mapLibraryName(name);
    }

    /** Loads the library if that has not happened yet; throws UnsatisfiedLinkError if it cannot. */
    synchronized void load() {
        if (loaded) {
            return;
        }
        List<String> tried = new ArrayList<>();
        String explicit = System.getProperty(property);
        if (explicit != null && !explicit.isBlank()) {
            Path lib = Path.of(explicit);
            if (!Files.isRegularFile(lib)) {
                throw new UnsatisfiedLinkError("jointppo native library not found at " + lib
                        + " (from -D" + property + "): build it with `cargo build --release -p "
                        + cargoPackage + "`, or give the path of " + fileName());
            }
            System.load(lib.toAbsolutePath().toString());
            loaded = true;
            return;
        }
        tried.add("-D" + property + " (not set)");

        try {
            Path lib = linuxX86_64() ? extract(NativeLibrary.class.getClassLoader(), fileName(), cacheRoot()) : null;
            if (lib != null) {
                System.load(lib.toString());
                loaded = true;
                return;
            }
            tried.add("class path resource " + RESOURCES + fileName() + ".files (none"
                    + (linuxX86_64() ? "" : ": not on linux-x86_64") + ")");
        } catch (IOException | UnsatisfiedLinkError | RuntimeException e) {
            tried.add("class path natives: " + e.getMessage());
        }

        try {
            System.loadLibrary(name);
            loaded = true;
            return;
        } catch (UnsatisfiedLinkError e) {
            tried.add("System.loadLibrary(\"" + name + "\"): " + e.getMessage());
        }

        Path inTree = BuildTree.root().map(r -> r.resolve("target/release").resolve(fileName())).orElse(null);
        if (inTree != null && Files.isRegularFile(inTree)) {
            System.load(inTree.toAbsolutePath().toString());
            loaded = true;
            return;
        }
        tried.add(inTree == null ? "the checkout's target/release (these classes are not in a checkout)"
                : inTree + " (no such file: `cargo build --release -p " + cargoPackage + "`)");
        throw new UnsatisfiedLinkError("jointppo native library " + fileName() + " not found; tried: "
                + String.join("; ", tried));
    }

    private static boolean linuxX86_64() {
        String os = System.getProperty("os.name", "").toLowerCase(Locale.ROOT);
        String arch = System.getProperty("os.arch", "").toLowerCase(Locale.ROOT);
        return os.startsWith("linux") && (arch.equals("amd64") || arch.equals("x86_64"));
    }

    /**
     * {@code lib} and the files its index names, extracted from {@code loader}'s resources under
     * {@link #RESOURCES} into {@code cacheRoot/SHA256-OF-THE-INDEX/} unless already there; the
     * path of {@code lib} there, or null when {@code loader} has no index for it.
     */
    static Path extract(ClassLoader loader, String lib, Path cacheRoot) throws IOException {
        String res = RESOURCES.substring(1);
        byte[] index;
        try (InputStream in = loader.getResourceAsStream(res + lib + ".files")) {
            if (in == null) {
                return null;
            }
            index = in.readAllBytes();
        }
        List<String[]> files = new ArrayList<>();
        for (String line : new String(index, StandardCharsets.UTF_8).split("\n")) {
            if (line.isBlank()) {
                continue;
            }
            String[] f = line.trim().split("\\s+\\*?", 2);
            if (f.length != 2 || f[0].length() != 64 || f[1].contains("/") || f[1].startsWith(".")) {
                throw new IOException("malformed line in " + RESOURCES + lib + ".files: " + line);
            }
            files.add(f);
        }
        if (files.isEmpty() || !files.get(files.size() - 1)[1].equals(lib)) {
            throw new IOException(RESOURCES + lib + ".files does not end with " + lib);
        }
        Path dir = cacheRoot.resolve(hex(sha256().digest(index)));
        Path path = dir.resolve(lib);
        if (Files.isRegularFile(dir.resolve(".complete")) && Files.isRegularFile(path)) {
            return path;
        }
        Files.createDirectories(dir);
        for (String[] f : files) {
            extractOne(loader, res + f[1], f[0], dir.resolve(f[1]));
        }
        Path marker = Files.createTempFile(dir, ".complete", ".tmp");
        move(marker, dir.resolve(".complete"));
        return path;
    }

    /** Resource {@code res} to {@code target}: a temporary file, its checksum checked, renamed. */
    private static void extractOne(ClassLoader loader, String res, String sha256, Path target) throws IOException {
        String file = target.getFileName().toString();
        Path tmp = Files.createTempFile(target.getParent(), "." + file, ".tmp");
        try {
            MessageDigest md = sha256();
            try (InputStream in = loader.getResourceAsStream(res);
                    OutputStream out = new DigestOutputStream(Files.newOutputStream(tmp), md)) {
                if (in == null) {
                    throw new IOException("no class path resource /" + res);
                }
                in.transferTo(out);
            }
            String got = hex(md.digest());
            if (!got.equals(sha256)) {
                throw new IOException("/" + res + " has sha256 " + got + ", its index says " + sha256);
            }
            tmp.toFile().setExecutable(true, false);
            move(tmp, target);
        } finally {
            Files.deleteIfExists(tmp);
        }
    }

    private static void move(Path from, Path to) throws IOException {
        try {
            Files.move(from, to, StandardCopyOption.ATOMIC_MOVE, StandardCopyOption.REPLACE_EXISTING);
        } catch (AtomicMoveNotSupportedException e) {
            Files.move(from, to, StandardCopyOption.REPLACE_EXISTING);
        }
    }

    private static Path cacheRoot() {
        String explicit = System.getProperty(CACHE_PROPERTY);
        if (explicit != null && !explicit.isBlank()) {
            return Path.of(explicit);
        }
        String xdg = System.getenv("XDG_CACHE_HOME");
        Path base = xdg != null && !xdg.isBlank() ? Path.of(xdg) : Path.of(System.getProperty("user.home"), ".cache");
        return base.resolve("jointppo").resolve("native");
    }

    private static MessageDigest sha256() {
        try {
            return MessageDigest.getInstance("SHA-256");
        } catch (NoSuchAlgorithmException e) {
            throw new IllegalStateException("no SHA-256 in this JVM", e);
        }
    }

    private static String hex(byte[] bytes) {
        return HexFormat.of().formatHex(bytes);
    }

    /** Loads {@link #JNI} if that has not happened yet; throws UnsatisfiedLinkError if missing. */
    static void ensureLoaded() {
        JNI.load();
    }

    /** Loads {@link #POLICY} if that has not happened yet; as {@link #ensureLoaded}. */
    static void ensurePolicyLoaded() {
        POLICY.load();
    }
}
