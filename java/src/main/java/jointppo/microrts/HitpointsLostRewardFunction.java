package jointppo.microrts;

import ai.rewardfunction.RewardFunctionInterface;
import rts.GameState;
import rts.PhysicalGameState;
import rts.TraceEntry;
import rts.units.Unit;

/**
 * The hitpoints the player's units lost in the cycle (a unit that died lost all it had), to be
 * weighed negative. Gym-μRTS's {@code Attack} pays for every attack ordered and nothing costs a
 * lost unit, so a trade of one worker for one is a gain; with this weighed against it the shaped
 * return counts the trades. Stateless, as {@link BarracksRewardFunction} is and for its reasons.
 */
public final class HitpointsLostRewardFunction extends RewardFunctionInterface {
    @Override
    public void computeReward(int maxplayer, int minplayer, TraceEntry te, GameState afterGs) {
        done = false;
        PhysicalGameState after = afterGs.getPhysicalGameState();
        long lost = 0;
        for (Unit before : te.getPhysicalGameState().getUnits()) {
            if (before.getPlayer() == maxplayer) {
                Unit now = after.getUnit(before.getID());
                lost += before.getHitPoints() - (now == null ? 0 : now.getHitPoints());
            }
        }
        reward = lost;
    }
}
