package jointppo.microrts;

import static org.junit.jupiter.api.Assertions.assertEquals;
import static org.junit.jupiter.api.Assertions.assertFalse;
import static org.junit.jupiter.api.Assertions.assertThrows;
import static org.junit.jupiter.api.Assertions.assertTrue;

import org.junit.jupiter.api.Test;

import rts.GameState;
import rts.PhysicalGameState;
import rts.units.Unit;
import rts.units.UnitTypeTable;

/** When a game counts as stalled, and the rule's text form with its errors. */
class StallBreakTest {
    private static GameState fresh(UnitTypeTable utt) throws Exception {
        return new GameState(PhysicalGameState.load(
                MicrortsHome.locate().resolve(GameMap.BASES_WORKERS_10X10.path()).toString(), utt), utt);
    }

    @Test
    void onlyUnitsMadeOrLostAndHitpointsCountAsChanges() throws Exception {
        UnitTypeTable utt = new UnitTypeTable();
        GameState gs = fresh(utt);
        StallBreak.Watch watch = new StallBreak(10, 3f).watch();
        assertFalse(watch.stalled(gs));
        Unit worker = gs.getPhysicalGameState().getUnits().stream()
                .filter(u -> u.getType().name.equals("Worker") && u.getPlayer() == 0).findFirst().orElseThrow();
        for (int t = 0; t < 10; t++) {
            worker.setX(t % 2 == 0 ? worker.getX() + 1 : worker.getX() - 1); // walking about is no change
            assertFalse(watch.stalled(gs), "cycle " + gs.getTime());
            gs.cycle();
        }
        assertTrue(watch.stalled(gs), "10 cycles without a change");
        worker.setResources(1);
        gs.getPhysicalGameState().getPlayer(1).setResources(4);
        assertTrue(watch.stalled(gs), "gathering ends no game");
        worker.setHitPoints(0);
        assertFalse(watch.stalled(gs), "a hitpoint lost");
        for (int t = 0; t < 10; t++) {
            gs.cycle();
        }
        assertTrue(watch.stalled(gs));
        gs.getPhysicalGameState().removeUnit(worker);
        assertFalse(watch.stalled(gs), "a unit lost");
        assertFalse(watch.stalled(fresh(utt)), "an earlier cycle is a new game");
        assertFalse(StallBreak.OFF.watch().stalled(gs), "OFF never stalls");
    }

    @Test
    void theRuleIsReadFromItsTextAndBadTextSaysWhatWasExpected() {
        assertEquals(new StallBreak(300, 3f), StallBreak.parse(" 300:3 ", "--stall"));
        assertEquals(StallBreak.OFF, StallBreak.parse("off", "--stall"));
        assertEquals(StallBreak.DEFAULT, StallBreak.parse(StallBreak.DEFAULT.text(), "--stall"));
        for (String bad : new String[] {"300", "a:3", "300:3:1", "", "on"}) {
            IllegalArgumentException e = assertThrows(IllegalArgumentException.class,
                    () -> StallBreak.parse(bad, "--stall"));
            assertTrue(e.getMessage().contains("--stall takes CYCLES:TEMPERATURE"), e.getMessage());
        }
        IllegalArgumentException negative = assertThrows(IllegalArgumentException.class,
                () -> StallBreak.parse("-1:3", "--stall"));
        assertTrue(negative.getMessage().contains("0 (never break) or more cycles"), negative.getMessage());
        IllegalArgumentException cold = assertThrows(IllegalArgumentException.class,
                () -> StallBreak.parse("300:0", "--stall"));
        assertTrue(cold.getMessage().contains("between 1e-4 and 1e4"), cold.getMessage());
    }
}
