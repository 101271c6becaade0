package jointppo;

import java.lang.ref.Cleaner;
import java.nio.file.Path;

/**
 * A PPO agent of the native library over {@code numEnvs} environments acting in lockstep: the
 * loop is {@code act -> step the environments -> observe}, and training happens inside
 * {@link #observe}: once {@code num_steps} steps are observed it runs a PPO update (bootstrapping
 * from the observations after the last step) and returns true. {@link #act} never trains, so
 * {@link #save} works at any point, also between {@code act} and {@code observe}.
 *
 * <p>Arrays are row-major over the environments: observations {@code [numEnvs * obsDim]},
 * masks {@code [numEnvs * maskLen]}, one reward/flag per environment. Acting outside training
 * (greedy, or sampling with {@code setTraining(false)}) takes any number of rows instead.
 * Every method checks its arguments in the native library and throws
 * <ul>
 *   <li>{@link IllegalArgumentException} for a null or wrong-length array, a non-finite value or a
 *       bad config (the message names the argument or the config key);
 *   <li>{@link IllegalStateException} once the agent is closed, or for a call out of order
 *       ({@code act} twice without {@code observe}, {@code observe} without {@code act});
 *   <li>{@link JointPpoException} for anything else (checkpoint, I/O, internal errors).
 * </ul>
 * A call that threw leaves the agent as it was. One agent may be used from one thread at a time
 * (calls from several threads are serialised); different agents run in parallel.
 */
public final class Agent implements AutoCloseable {
    private final long handle;
    private final int numEnvs;
    private final int obsDim;
    private final int numSubActions;
    private final int maskLen;
    /** Frees the native agent on {@link #close}, or once this object is unreachable. */
    private final Cleaner.Cleanable release;

    private static final Cleaner CLEANER = Cleaner.create();

    private Agent(long handle) {
        this.handle = handle;
        this.release = CLEANER.register(this, () -> Native.close(handle));
        int[] shape = Native.shape(handle);
        this.numEnvs = shape[0];
        this.obsDim = shape[1];
        this.numSubActions = shape[2];
        this.maskLen = shape[3];
    }

    /** A new agent from a TOML config (see configs/), with {@code key.path=value} overrides. */
    public static Agent create(String configToml, String... overrides) {
        return new Agent(Native.create(configToml, overrides));
    }

    /** The agent behind a handle the native library just created. */
    static Agent adopt(long handle) {
        return new Agent(handle);
    }

    /**
     * An agent saved by {@link #save}, with its config, optimiser and rollout state; {@code
     * key.path=value} overrides change the saved config's hyperparameters (learning rate,
     * {@code total_timesteps}, loss, ...) but not what shapes the agent ({@code num_envs},
     * {@code num_steps}, network, spaces: an IllegalArgumentException).
     */
    public static Agent load(Path checkpoint, String... overrides) {
        return new Agent(Native.load(checkpoint.toString(), overrides));
    }

    /**
     * Samples actions for {@code obs.length / obsDim} rows (with as many masks). In training
     * mode (the default) the rows are the {@code numEnvs} environments, exactly, and the step is
     * recorded: {@link #observe} must follow. After {@code setTraining(false)} any number of rows
     * is acted on (a bot acts on one) and nothing is recorded.
     */
    public Action act(float[] obs, boolean[] masks) {
        return act(obs, masks, false);
    }

    /**
     * The most likely legal actions for any number of observations ({@code obs.length / obsDim}
     * rows, with as many masks), not only {@code numEnvs}; records nothing, whatever the mode.
     */
    public Action actGreedy(float[] obs, boolean[] masks) {
        return act(obs, masks, true);
    }

    private Action act(float[] obs, boolean[] masks, boolean greedy) {
        // Sized for the rows given; for an unusable obs (null, not whole rows) the native call
        // throws before it writes anything, so any size does.
        boolean wholeRows = obs != null && obs.length > 0 && obs.length % obsDim == 0;
        int rows = wholeRows ? obs.length / obsDim : numEnvs;
        Action out = new Action(new float[rows * numSubActions],
                new float[rows * numSubActions], new float[rows], numSubActions);
        Native.act(handle, obs, masks, greedy, out.actions(), out.logp(), out.values());
        return out;
    }

    /**
     * The outcome of the last {@link #act}: per environment the reward and whether the episode
     * terminated or was truncated (time limit), and {@code nextObs} ({@code [numEnvs * obsDim]}),
     * the observations after the step, which the next {@code act} will see (after a reset where
     * an episode ended). Truncated episodes bootstrap from the value of the state they last acted
     * in.
     *
     * @return true when this step completed a rollout ({@code num_steps} steps observed) and a
     *     PPO update ran, bootstrapping from {@code nextObs}: the time to read {@link #stats}
     *     and to checkpoint. Always false out of training mode.
     */
    public boolean observe(float[] rewards, boolean[] terminated, boolean[] truncated, float[] nextObs) {
        return Native.observe(handle, rewards, terminated, truncated, nextObs, null);
    }

    /**
     * {@link #observe(float[], boolean[], boolean[], float[])} with the observations that
     * truncated episodes ended in ({@code finalObs}, {@code [numEnvs * obsDim]}, read only for
     * truncated rows) to bootstrap them from.
     *
     * @return true when a PPO update ran (see the other overload)
     */
    public boolean observe(float[] rewards, boolean[] terminated, boolean[] truncated, float[] nextObs,
            float[] finalObs) {
        if (finalObs == null) {
            throw new IllegalArgumentException("invalid argument `finalObs`: is null");
        }
        return Native.observe(handle, rewards, terminated, truncated, nextObs, finalObs);
    }

    /**
     * Behaviour cloning: trains the actor to choose {@code actions} ({@code [rows *
     * numSubActions]}, another player's choices, each legal under its row of {@code masks}) on
     * {@code obs} ({@code [rows * obsDim]}): {@code epochs} passes of shuffled minibatches of
     * {@code minibatch} rows, each an Adam step on the per-head cross-entropy over the heads that
     * take part, at the config's learning rate. A bootstrap before PPO, between rollouts only
     * ({@link IllegalStateException} while a rollout is unfinished); discrete actions only.
     *
     * @return the loss over all rows after the last step (nats per row)
     */
    public float imitate(float[] obs, boolean[] masks, float[] actions, int epochs, int minibatch) {
        return Native.imitate(handle, obs, masks, actions, epochs, minibatch);
    }

    /**
     * In training mode (the default) {@code act} records experience and {@code observe} trains;
     * out of it sampling acts on any number of rows and nothing is recorded or trained.
     */
    public void setTraining(boolean training) {
        Native.setTraining(handle, training);
    }

    /**
     * Writes a checkpoint ({@code .safetensors}) from which a run continues exactly, at any point:
     * saved between {@code act} and {@code observe}, the loaded agent expects that observe.
     */
    public void save(Path checkpoint) {
        Native.save(handle, checkpoint.toString());
    }

    /**
     * The counters and the latest update's statistics, parsed from JSON: read it when
     * {@link #observe} returns true (once per update), not every step.
     */
    public Stats stats() {
        return Stats.fromJson(Native.statsJson(handle));
    }

    public int numEnvs() {
        return numEnvs;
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

    /**
     * Writes the policy file of this agent (what acting needs: the actor's weights, the
     * observation statistics, the action space; no optimiser, critic or rollout), which
     * {@link Policy#load} reads without libtorch. Whole or not at all, as {@link #save}.
     */
    public void exportPolicy(Path policyFile) {
        Native.exportPolicy(handle, policyFile.toString());
    }

    /** Frees the native agent; later calls throw {@link IllegalStateException}. Idempotent. */
    @Override
    public void close() {
        release.clean();
    }
}
