package jointppo;

import java.lang.ref.Cleaner;
import java.nio.file.Path;

/**
 * A trained policy for acting only, in the play-only native library (libjointppo_policy_jni.so,
 * which needs no libtorch): loaded from a policy file ({@code jointppo export}, or
 * {@link Agent#exportPolicy}) or straight from a checkpoint, it acts on any number of rows,
 * sampled ({@link #act}) or greedy ({@link #actGreedy}), masks applied, raw observations
 * normalised as the agent that trained it did. Greedy actions are the libtorch agent's
 * ({@link Agent#actGreedy}) on the same observations.
 *
 * <p>Arrays are row-major: observations {@code [rows * obsDim]}, masks {@code [rows * maskLen]}
 * (empty for continuous actions). The returned {@link Action} holds {@code [rows *
 * numSubActions]} actions; a policy has no critic and reports no log-probabilities, so its
 * {@code logp} and {@code values} are empty. A head whose mask leaves it no legal choice takes no
 * part (action 0), as in {@link Agent}; a masked-out choice is never returned. Every method checks
 * its arguments in the native
 * library and throws, as {@link Agent} does,
 * <ul>
 *   <li>{@link IllegalArgumentException} for a null or wrong-length array, or a non-finite
 *       value (also one the policy computes from huge observations; the message names it);
 *   <li>{@link IllegalStateException} once the policy is closed;
 *   <li>{@link JointPpoException} for anything else (a missing, corrupted or foreign file).
 * </ul>
 * A call that threw leaves the policy as it was. One policy may be used from several threads
 * (calls are serialised); different policies act in parallel.
 */
public final class Policy implements AutoCloseable {
    private final long handle;
    private final int obsDim;
    private final int numSubActions;
    private final int maskLen;
    /** Frees the native policy on {@link #close}, or once this object is unreachable. */
    private final Cleaner.Cleanable release;

    private static final Cleaner CLEANER = Cleaner.create();

    private Policy(long handle) {
        this.handle = handle;
        this.release = CLEANER.register(this, () -> PolicyNative.close(handle));
        int[] shape = PolicyNative.shape(handle);
        this.obsDim = shape[0];
        this.numSubActions = shape[1];
        this.maskLen = shape[2];
    }

    /** A policy file, or the acting part of a checkpoint (its critic, optimiser and rollout are ignored). */
    public static Policy load(Path file) {
        if (file == null) {
            throw new IllegalArgumentException("invalid argument `file`: is null");
        }
        return new Policy(PolicyNative.load(file.toString()));
    }

    /**
     * The same policy for a map of {@code height x width} cells, as a new policy (close it as
     * any other): a gridnet's weights do not depend on the map size, so a policy trained on one
     * microRTS map plays another. Throws {@link IllegalArgumentException} for any other network,
     * a policy that normalises observations (its statistics are per cell of its own map), a
     * size below 1, or a map too large (acting on it would take more than half of the machine's
     * memory, or its sizes exceed what a Java array holds).
     */
    public Policy forMap(int height, int width) {
        return new Policy(PolicyNative.forMap(handle, height, width));
    }

    /** Samples actions for {@code obs.length / obsDim} rows (with as many masks). */
    public Action act(float[] obs, boolean[] masks) {
        return act(obs, masks, false);
    }

    /** The most likely legal actions (Gaussian means) for {@code obs.length / obsDim} rows. */
    public Action actGreedy(float[] obs, boolean[] masks) {
        return act(obs, masks, true);
    }

    private Action act(float[] obs, boolean[] masks, boolean greedy) {
        // Sized for the rows given; for an unusable obs the native call throws before it writes.
        boolean wholeRows = obs != null && obs.length > 0 && obs.length % obsDim == 0;
        int rows = wholeRows ? obs.length / obsDim : 1;
        float[] actions = new float[rows * numSubActions];
        PolicyNative.act(handle, obs, masks, greedy, actions);
        return new Action(actions, new float[0], new float[0], numSubActions);
    }

    /**
     * Discrete actions for {@code masks.length / maskLen} mask rows that all see the one
     * observation {@code obs} ({@code obsDim} values): one forward pass, each row then drawn
     * under its own mask as {@link #act} ({@code greedy} false) or {@link #actGreedy} would draw
     * it from that observation. For a bot short of time: its remaining units choose from one
     * pass instead of one pass each.
     */
    public Action actEachMask(float[] obs, boolean[] masks, boolean greedy) {
        boolean wholeRows = masks != null && maskLen > 0 && masks.length > 0 && masks.length % maskLen == 0;
        int rows = wholeRows ? masks.length / maskLen : 1;
        float[] actions = new float[rows * numSubActions];
        PolicyNative.actEachMask(handle, obs, masks, greedy, actions);
        return new Action(actions, new float[0], new float[0], numSubActions);
    }

    /** Restarts the random stream {@link #act} samples from: same seed, same calls, same actions. */
    public void seed(long seed) {
        PolicyNative.seed(handle, seed);
    }

    /**
     * Sets how sharply {@link #act} samples: logits are divided by {@code t} (Gaussian noise
     * scaled by it) before sampling; 1, the default, samples the policy as trained, smaller
     * values lean towards {@link #actGreedy}'s choices. {@code t} must lie between 1e-4 and 1e4,
     * where sampling is computed exactly (else {@link IllegalArgumentException}).
     */
    public void setTemperature(float t) {
        PolicyNative.setTemperature(handle, t);
    }

    public int obsDim() {
        return obsDim;
    }

    public int numSubActions() {
        return numSubActions;
    }

    public int maskLen() {
        return maskLen;
    }

    /** Frees the native policy; later calls throw {@link IllegalStateException}. Idempotent. */
    @Override
    public void close() {
        release.clean();
    }
}
