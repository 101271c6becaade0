package jointppo.microrts;

import static org.junit.jupiter.api.Assertions.assertEquals;

import org.junit.jupiter.api.Test;

import rts.GameState;
import rts.PhysicalGameState;
import rts.TraceEntry;
import rts.units.Unit;
import rts.units.UnitTypeTable;

/** Our rewards on states built by hand: when they pay, and for whom. */
class OurRewardFunctionsTest {
    private static final UnitTypeTable UTT = new UnitTypeTable();

    @Test
    void paysForABarracksThatStandsWhereNoneStood() throws Exception {
        assertEquals(1, reward(0, 1, 0), "the first barracks");
        assertEquals(0, reward(1, 2, 0), "a second one beside the first");
        assertEquals(0, reward(1, 1, 0), "one that stood already");
        assertEquals(0, reward(0, 0, 0), "none yet");
        assertEquals(1, reward(0, 1, 1), "player 1's first, paid to player 1");
        assertEquals(0, reward(0, 1, 1, 0), "the opponent's first is not ours");
    }

    @Test
    void hitpointsLostCountsTheDamageAndTheDeadOfOnePlayer() throws Exception {
        PhysicalGameState before = withBarracks(0, 0);
        PhysicalGameState after = before.clone();
        Unit base = unitOf(after, 0, "Base");
        base.setHitPoints(base.getHitPoints() - 3);
        after.removeUnit(unitOf(after, 0, "Worker"));
        after.removeUnit(unitOf(after, 1, "Worker"));
        HitpointsLostRewardFunction f = new HitpointsLostRewardFunction();
        f.computeReward(0, 1, new TraceEntry(before, 0), new GameState(after, UTT));
        assertEquals(4, f.getReward(), "3 off the base, the dead worker's 1");
        f.computeReward(1, 0, new TraceEntry(before, 0), new GameState(after, UTT));
        assertEquals(1, f.getReward(), "player 1 lost its worker only");
        f.computeReward(0, 1, new TraceEntry(before, 0), new GameState(before, UTT));
        assertEquals(0, f.getReward(), "nothing happened");
    }

    private static Unit unitOf(PhysicalGameState pgs, int player, String type) {
        return pgs.getUnits().stream().filter(u -> u.getPlayer() == player && u.getType().name.equals(type))
                .findFirst().orElseThrow();
    }

    /** The reward to {@code player} when {@code owner}'s barracks go from {@code before} to {@code after}. */
    private static double reward(int before, int after, int owner) throws Exception {
        return reward(before, after, owner, owner);
    }

    private static double reward(int before, int after, int owner, int player) throws Exception {
        BarracksRewardFunction f = new BarracksRewardFunction();
        f.computeReward(player, 1 - player, new TraceEntry(withBarracks(before, owner), 0),
                new GameState(withBarracks(after, owner), UTT));
        return f.getReward();
    }

    /** The 10x10 map with {@code n} barracks of {@code owner} on its middle row. */
    private static PhysicalGameState withBarracks(int n, int owner) throws Exception {
        PhysicalGameState pgs = PhysicalGameState.load(
                MicrortsHome.locate().resolve(GameMap.BASES_WORKERS_10X10.path()).toString(), UTT);
        for (int i = 0; i < n; i++) {
            pgs.addUnit(new Unit(owner, UTT.getUnitType("Barracks"), 2 + 2 * i, 5));
        }
        return pgs;
    }
}
