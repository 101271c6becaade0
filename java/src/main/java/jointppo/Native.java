package jointppo;

/**
 * The raw native methods of crates/jointppo-jni: plumbing behind {@link Agent}, not an API.
 * Handles are registry ids; every method throws the exceptions {@link Agent} documents.
 */
final class Native {
    static {
        NativeLibrary.ensureLoaded();
    }

    private Native() {}

    static native long create(String configToml, String[] overrides);

    static native long load(String path, String[] overrides);

    static native long trainAsync(String configToml, String[] overrides,
            java.util.function.IntFunction<? extends BatchEnv> envsOfSampler,
            java.util.function.Consumer<String> onUpdate);

    static native void save(long handle, String path);

    static native void exportPolicy(long handle, String path);

    static native void close(long handle);

    /** {num_envs, obs_dim, n_sub, mask_len}. */
    static native int[] shape(long handle);

    /**
     * Acts on {@code obs.length / obsDim} rows, filling {@code actions} and {@code logp}
     * ({@code [rows * nSub]}) and {@code values} ({@code [rows]}); a training agent sampling
     * takes exactly {@code numEnvs} rows and records the step.
     */
    static native void act(long handle, float[] obs, boolean[] masks, boolean greedy,
            float[] actions, float[] logp, float[] values);

    /**
     * The outcome of the pending step; {@code nextObs} is required, {@code finalObs} may be null.
     * Returns whether a PPO update ran (once {@code num_steps} steps are observed).
     */
    static native boolean observe(long handle, float[] rewards, boolean[] terminated,
            boolean[] truncated, float[] nextObs, float[] finalObs);

    static native void setTraining(long handle, boolean training);

    static native float imitate(long handle, float[] obs, boolean[] masks, float[] actions, int epochs,
            int minibatch);

    static native String statsJson(long handle);
}
