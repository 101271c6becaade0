package jointppo;

/**
 * The raw native methods of crates/jointppo-policy-jni (libjointppo_policy_jni.so, no libtorch):
 * plumbing behind {@link Policy}, not an API, in the convention of {@link Native}. Handles are
 * registry ids; every method throws the exceptions {@link Policy} documents.
 */
final class PolicyNative {
    static {
        NativeLibrary.ensurePolicyLoaded();
    }

    private PolicyNative() {}

    static native long load(String path);

    static native long forMap(long handle, int height, int width);

    static native void close(long handle);

    /** {obs_dim, n_sub, mask_len}. */
    static native int[] shape(long handle);

    static native void seed(long handle, long seed);

    static native void setTemperature(long handle, float t);

    /** Acts on {@code obs.length / obsDim} rows, filling {@code actions} ({@code [rows * nSub]}). */
    static native void act(long handle, float[] obs, boolean[] masks, boolean greedy, float[] actions);

    /** One observation, {@code masks.length / maskLen} mask rows, one forward pass. */
    static native void actEachMask(long handle, float[] obs, boolean[] masks, boolean greedy,
            float[] actions);
}
