package jointppo.microrts;

/**
 * What the environments return, row-major over the envs. {@code obs} and {@code masks} are the
 * next observations (after a reset where an episode ended), {@code rewards} the six raw rewards
 * weighted, {@code outcomes[i]} how env {@code i}'s game ended, or null while it goes on.
 * A truncated episode hit the step limit undecided; a terminated one was won or lost.
 * {@code gameRewards[i]}, where env {@code i}'s game ended, is the six raw rewards
 * ({@link MicroRtsVecEnv#REWARDS}, unweighted) summed over that game: what the agent did in it.
 */
public record Step(float[] obs, boolean[] masks, float[] rewards, boolean[] terminated,
        boolean[] truncated, GameOutcome[] outcomes, double[][] gameRewards) {}
