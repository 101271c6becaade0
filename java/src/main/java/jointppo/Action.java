package jointppo;

/**
 * What {@link Agent#act} or {@link Agent#actGreedy} chose for each row it acted on (one per
 * environment in training), row-major: {@code actions} and {@code logp} are
 * {@code [rows * numSubActions]} (discrete choices as whole numbers, 0 for an inactive
 * sub-action), {@code values} the critic's {@code [rows]}. A {@link Policy} (acting only) has
 * no critic and reports no log-probabilities: its {@code logp} and {@code values} are empty.
 */
public record Action(float[] actions, float[] logp, float[] values, int numSubActions) {
    /** Sub-action {@code k} of row (environment) {@code env}, as an integer choice. */
    public int choice(int env, int k) {
        return Math.round(actions[env * numSubActions + k]);
    }
}
