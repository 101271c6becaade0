package jointppo.microrts;

import static org.junit.jupiter.api.Assertions.assertEquals;
import static org.junit.jupiter.api.Assertions.assertNull;
import static org.junit.jupiter.api.Assertions.assertSame;

import java.util.ArrayList;
import java.util.List;

import org.junit.jupiter.api.Test;

import ai.PassiveAI;
import ai.core.AI;
import rts.GameState;
import rts.PhysicalGameState;
import rts.PlayerAction;
import rts.units.UnitTypeTable;

/** Match's game loop as microRTS's tournaments run it: a bot that throws loses there and then. */
class MatchTest {
    private static final GameMap MAP = GameMap.BASES_WORKERS_10X10;

    /** PassiveAI until cycle {@code at}, where its {@code getAction} throws. */
    private static final class CrashingAI extends PassiveAI {
        final int at;
        final RuntimeException failure = new IllegalStateException("search ran out of nodes");

        CrashingAI(int at) {
            this.at = at;
        }

        @Override
        public PlayerAction getAction(int player, GameState gs) {
            if (gs.getTime() == at) {
                throw failure;
            }
            return super.getAction(player, gs);
        }

        @Override
        public AI clone() {
            return new CrashingAI(at);
        }
    }

    @Test
    void aBotThatThrowsLosesTheGameAtThatCycle() throws Exception {
        UnitTypeTable utt = new UnitTypeTable();
        for (Seat seat : Seat.values()) {
            CrashingAI crashing = new CrashingAI(37);
            Match.Result r = Match.playFrom(seat, MicrortsHome.locate(), MAP, utt, new PassiveAI(), crashing, 500);
            int loser = 1 - seat.player();
            assertEquals(loser, r.crashed(), "the player that threw");
            assertSame(crashing.failure, r.crash());
            assertEquals(37, r.cycles(), "the game stops where it threw");
            assertEquals(GameOutcome.WIN, r.outcomeFor(seat.player()));
            assertEquals(GameOutcome.LOSS, r.outcomeFor(loser));
            assertEquals(38, r.getActionNanos().get(loser).size(), "its calls, the one that threw included");
        }
        List<Integer> watched = new ArrayList<>();
        Match.Result calm = Match.playTimed(MicrortsHome.locate(), MAP, utt, new PassiveAI(), new PassiveAI(), 100,
                gs -> watched.add(gs.getTime()));
        assertEquals(100, watched.size(), "the watcher sees every cycle");
        assertEquals(1, watched.get(0));
        assertEquals(100, watched.get(99));
        assertEquals(-1, calm.crashed());
        assertNull(calm.crash());
        assertEquals(GameOutcome.DRAW, calm.outcome());
    }

    @Test
    void theCensusCountsEachPlayersUnitsAndBank() throws Exception {
        UnitTypeTable utt = new UnitTypeTable();
        GameState gs = new GameState(PhysicalGameState.load(
                MicrortsHome.locate().resolve(MAP.path()).toString(), utt), utt);
        assertEquals("player 0 Base 1, Worker 1, bank 5 | player 1 Base 1, Worker 1, bank 5", Evaluate.census(gs));
    }
}
