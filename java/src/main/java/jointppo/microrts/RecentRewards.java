package jointppo.microrts;

import java.util.ArrayDeque;

/**
 * The raw rewards ({@link MicroRtsVecEnv#REWARDS}) of the most recent finished games, averaged per
 * game: how many buildings, workers and combat units the agent made, what it harvested and hit.
 * A win rate says whether a curriculum works; these say what the policy does (thread-safe).
 */
final class RecentRewards {
    private final int window;
    private final ArrayDeque<double[]> recent = new ArrayDeque<>();

    RecentRewards(int window) {
        this.window = window;
    }

    /** Records one finished game's raw rewards, summed over the game. */
    synchronized void record(double[] gameRewards) {
        if (gameRewards.length != MicroRtsVecEnv.REWARDS.size()) {
            throw new IllegalArgumentException("a game has " + MicroRtsVecEnv.REWARDS.size()
                    + " raw rewards, got " + gameRewards.length);
        }
        recent.addLast(gameRewards.clone());
        if (recent.size() > window) {
            recent.removeFirst();
        }
    }

    /** Each reward's mean over the recent games; NaN before any game ended. */
    synchronized double[] means() {
        double[] sum = new double[MicroRtsVecEnv.REWARDS.size()];
        for (double[] game : recent) {
            for (int j = 0; j < sum.length; j++) {
                sum[j] += game[j];
            }
        }
        for (int j = 0; j < sum.length; j++) {
            sum[j] /= recent.size();
        }
        return sum;
    }
}
