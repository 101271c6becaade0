package jointppo;

import java.nio.file.Files;
import java.nio.file.Path;

/**
 * Loads libjointppo_jni.so once: from the system property {@code jointppo.library.path} when
 * set, else from the cargo build output next to this checkout (target/release/). Likewise the
 * play-only libjointppo_policy_jni.so (no libtorch), which {@link Policy} uses, from
 * {@code jointppo.policy.library.path}.
 */
final class NativeLibrary {
    static final String PROPERTY = "jointppo.library.path";
    private static final String RELATIVE = "target/release/libjointppo_jni.so";
    static final String POLICY_PROPERTY = "jointppo.policy.library.path";
    private static final String POLICY_RELATIVE = "target/release/libjointppo_policy_jni.so";

    private NativeLibrary() {}

    private static final class Holder {
        static {
            load(PROPERTY, RELATIVE, "jointppo-jni", "libjointppo_jni.so");
        }

        static void touch() {}
    }

    private static final class PolicyHolder {
        static {
            load(POLICY_PROPERTY, POLICY_RELATIVE, "jointppo-policy-jni", "libjointppo_policy_jni.so");
        }

        static void touch() {}
    }

    private static void load(String property, String relative, String crate, String file) {
        Path lib = BuildTree.locate(property, relative).orElse(null);
        if (lib == null || !Files.isRegularFile(lib)) {
            throw new UnsatisfiedLinkError("jointppo native library not found"
                    + (lib == null ? "" : " at " + lib)
                    + ": build it with `cargo build --release -p " + crate + "`, or pass -D"
                    + property + "=/path/to/" + file);
        }
        System.load(lib.toAbsolutePath().toString());
    }

    /** Loads the library if that has not happened yet; throws UnsatisfiedLinkError if missing. */
    static void ensureLoaded() {
        Holder.touch();
    }

    /** Loads the play-only library if that has not happened yet; as {@link #ensureLoaded}. */
    static void ensurePolicyLoaded() {
        PolicyHolder.touch();
    }
}
