package jointppo.microrts;

import java.util.List;

import jointppo.BatchEnv;

/**
 * {@link MicroRtsVecEnv} as a {@link BatchEnv} for one sampler of the asynchronous learner,
 * recording game outcomes as they happen. JNIVecClient restarts a game before it
 * returns, so a truncated episode's final observation is the one it last acted in (the same
 * bootstrap the serial loop uses).
 */
final class MicroRtsBatchEnv implements BatchEnv {
    private final MicroRtsVecEnv env;
    private final List<Opponent> opponents;
    private final MetricsLog metrics;
    private Step current;

    /** Game outcomes go to {@code metrics}, which the other samplers share. */
    MicroRtsBatchEnv(MicroRtsVecEnv env, List<Opponent> opponents, MetricsLog metrics) {
        this.env = env;
        this.opponents = opponents;
        this.metrics = metrics;
    }

    @Override
    public void reset(float[] obs) {
        current = env.reset();
        System.arraycopy(current.obs(), 0, obs, 0, obs.length);
    }

    @Override
    public void masks(boolean[] masks) {
        System.arraycopy(current.masks(), 0, masks, 0, masks.length);
    }

    @Override
    public void step(float[] actions, float[] obs, float[] rewards, boolean[] terminated, boolean[] truncated,
            float[] finalObs) {
        int n = env.numEnvs();
        int[][] issued = new int[n][MicroRtsVecEnv.SUB_ACTIONS];
        for (int i = 0; i < n; i++) {
            for (int k = 0; k < MicroRtsVecEnv.SUB_ACTIONS; k++) {
                issued[i][k] = Math.round(actions[i * MicroRtsVecEnv.SUB_ACTIONS + k]);
            }
        }
        Step next = env.step(issued);
        int d = env.obsDim();
        for (int i = 0; i < n; i++) {
            if (next.truncated()[i]) {
                System.arraycopy(current.obs(), i * d, finalObs, i * d, d);
            }
            if (next.outcomes()[i] != null) {
                metrics.record(opponents.get(i), env.seat(i), env.map(i), next.outcomes()[i],
                        next.gameRewards()[i]);
            }
        }
        System.arraycopy(next.obs(), 0, obs, 0, obs.length);
        System.arraycopy(next.rewards(), 0, rewards, 0, n);
        System.arraycopy(next.terminated(), 0, terminated, 0, n);
        System.arraycopy(next.truncated(), 0, truncated, 0, n);
        current = next;
    }
}
