package jointppo.microrts;

import ai.rewardfunction.RewardFunctionInterface;
import rts.GameState;
import rts.PhysicalGameState;
import rts.TraceEntry;

/**
 * 1 in the cycle a barracks of the player's completes while it has none standing: its first of
 * the game, or its first again after losing every one. Gym-μRTS's {@code ProduceBuilding} pays when
 * a worker is <em>told</em> to build, and so buys barracks that are started, spammed and never
 * finished; this pays for a barracks that stands, and only for the one that lets combat units be
 * made. Stateless (the state before the cycle is the trace entry's), as Gym-μRTS's are: one
 * instance serves every env, and the engine also calls it on cloned states.
 */
public final class BarracksRewardFunction extends RewardFunctionInterface {
    @Override
    public void computeReward(int maxplayer, int minplayer, TraceEntry te, GameState afterGs) {
        done = false;
        boolean hadNone = barracks(te.getPhysicalGameState(), maxplayer) == 0;
        reward = hadNone && barracks(afterGs.getPhysicalGameState(), maxplayer) > 0 ? 1 : 0;
    }

    private static long barracks(PhysicalGameState pgs, int player) {
        return pgs.getUnits().stream()
                .filter(u -> u.getPlayer() == player && "Barracks".equals(u.getType().name))
                .count();
    }
}
