package jointppo.microrts;

import static org.junit.jupiter.api.Assertions.assertEquals;

import org.junit.jupiter.api.Test;

import rts.GameState;
import rts.PhysicalGameState;
import rts.TraceEntry;
import rts.units.Unit;
import rts.units.UnitTypeTable;

/** The first-barracks reward on states built by hand: when it pays, for whom. */
class BarracksRewardFunctionTest {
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
