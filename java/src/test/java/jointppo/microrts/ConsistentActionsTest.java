package jointppo.microrts;

import static org.junit.jupiter.api.Assertions.assertEquals;
import static org.junit.jupiter.api.Assertions.assertTrue;

import java.io.ByteArrayOutputStream;
import java.io.PrintStream;
import java.nio.charset.StandardCharsets;
import java.nio.file.Path;
import java.util.List;

import org.junit.jupiter.api.Test;
import org.junit.jupiter.api.io.TempDir;

import jointppo.Agent;
import rts.GameState;
import rts.PhysicalGameState;
import rts.Player;
import rts.PlayerAction;
import rts.UnitAction;
import rts.units.Unit;
import rts.units.UnitTypeTable;

/**
 * The bot's actions of one cycle never conflict (two units claiming a cell, more resources than
 * the player has): microRTS reports every such conflict with "Inconsistent actions were
 * executed!" on System.err, and none may appear in whole games from either seat.
 */
class ConsistentActionsTest {
    private static final String REPORT = "Inconsistent actions were executed!";

    /** What microRTS prints on System.err while {@code body} runs. */
    private static String errorsOf(ThrowingRunnable body) throws Exception {
        PrintStream err = System.err;
        ByteArrayOutputStream captured = new ByteArrayOutputStream();
        try {
            System.setErr(new PrintStream(captured, true, StandardCharsets.UTF_8));
            body.run();
        } finally {
            System.setErr(err);
        }
        return captured.toString(StandardCharsets.UTF_8);
    }

    private interface ThrowingRunnable {
        void run() throws Exception;
    }

    @Test
    void actionsClaimingACellTwiceOrABusyCellWaitInsteadOfConflicting() throws Exception {
        UnitTypeTable utt = new UnitTypeTable();
        PhysicalGameState pgs = new PhysicalGameState(5, 5);
        pgs.addPlayer(new Player(0, 5));
        pgs.addPlayer(new Player(1, 5));
        Unit a = new Unit(0, utt.getUnitType("Worker"), 1, 2);
        Unit b = new Unit(0, utt.getUnitType("Worker"), 3, 2);
        Unit busy = new Unit(0, utt.getUnitType("Worker"), 2, 0);
        Unit d = new Unit(0, utt.getUnitType("Worker"), 1, 1);
        for (Unit u : List.of(a, b, busy, d, new Unit(1, utt.getUnitType("Base"), 4, 4))) {
            pgs.addUnit(u);
        }
        GameState gs = new GameState(pgs, utt);
        PlayerAction earlier = new PlayerAction();
        earlier.addUnitAction(busy, new UnitAction(UnitAction.TYPE_MOVE, UnitAction.DIRECTION_DOWN)); // into (2,1)
        gs.issueSafe(earlier);
        gs.cycle(); // the move takes several cycles: (2,1) stays claimed
        PlayerAction decoded = new PlayerAction();
        decoded.addUnitAction(a, new UnitAction(UnitAction.TYPE_MOVE, UnitAction.DIRECTION_RIGHT)); // into (2,2)
        decoded.addUnitAction(b, new UnitAction(UnitAction.TYPE_MOVE, UnitAction.DIRECTION_LEFT)); // into (2,2) too
        decoded.addUnitAction(d, new UnitAction(UnitAction.TYPE_MOVE, UnitAction.DIRECTION_RIGHT)); // into busy (2,1)
        // As decoded, microRTS reports them (so the report is what the whole-game test would see).
        GameState raw = gs.clone();
        PlayerAction rawAction = decoded.clone();
        rawAction.fillWithNones(raw, 0, 1);
        assertTrue(errorsOf(() -> raw.issue(rawAction)).contains(REPORT));

        PlayerAction pa = JointPPOBot.consistent(decoded, gs, 0);
        assertEquals(UnitAction.TYPE_MOVE, pa.getAction(a).getType(), "the first claim of (2,2) stands");
        assertEquals(UnitAction.TYPE_NONE, pa.getAction(b).getType(), "the second claim of (2,2) waits");
        assertEquals(UnitAction.TYPE_NONE, pa.getAction(d).getType(), "the claim of the busy cell waits");
        assertEquals("", errorsOf(() -> gs.issue(pa)).trim());
    }

    @Test
    void wholeGamesFromBothSeatsHaveNoInconsistentActions(@TempDir Path dir) throws Exception {
        // An untrained policy samples all over its masks, so it tries the most conflicting actions.
        Path untrained = dir.resolve("untrained.safetensors");
        try (Agent agent = TestAgents.untrained(GameMap.BASES_WORKERS_10X10, 1)) {
            agent.save(untrained);
        }
        UnitTypeTable utt = new UnitTypeTable();
        List<Opponent> opponents = List.of(Opponent.PASSIVE, Opponent.RANDOM_BIASED, Opponent.parse("workerrush"),
                Opponent.COACAI);
        JointPPOBot bot = new JointPPOBot(utt, untrained, false);
        String log;
        try {
            log = errorsOf(() -> {
                for (Opponent o : opponents) {
                    for (Seat seat : Seat.values()) {
                        Match.playFrom(seat, MicrortsHome.locate(), GameMap.BASES_WORKERS_10X10, utt, bot,
                                o.create(utt), 1500);
                    }
                }
            });
        } finally {
            bot.close();
        }
        int reports = log.split(java.util.regex.Pattern.quote(REPORT), -1).length - 1;
        assertEquals(0, reports, "microRTS reported inconsistent actions:\n"
                + log.substring(0, Math.min(log.length(), 2000)));
    }
}
