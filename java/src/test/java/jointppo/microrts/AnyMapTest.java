package jointppo.microrts;

import static org.junit.jupiter.api.Assertions.assertEquals;
import static org.junit.jupiter.api.Assertions.assertThrows;
import static org.junit.jupiter.api.Assertions.assertTrue;

import java.io.ByteArrayOutputStream;
import java.io.PrintStream;
import java.nio.file.Files;
import java.nio.file.Path;
import java.util.ArrayList;
import java.util.List;

import org.junit.jupiter.api.Test;
import org.junit.jupiter.api.io.TempDir;

import ai.abstraction.partialobservability.POWorkerRush;
import rts.GameState;
import rts.PhysicalGameState;
import rts.PlayerAction;
import rts.UnitAction;
import rts.units.UnitTypeTable;

/**
 * The bot as a tournament builds it ({@code new JointPPOBot(utt)}, the default model) on every
 * map it may be given: each of the competition's eight public maps and a map it has never seen
 * (made here: 7x11, walls, two bases a player), from both seats, never throwing, each game
 * saying once which model plays it (a specialist on its own map, else the fallback).
 */
class AnyMapTest {
    /** Cycles per game: enough for every unit type to act, short enough for the suite. */
    static final int CYCLES = 60;

    @Test
    void theBotPlaysEveryCompetitionMapAndAnUnseenOneFromBothSeats(@TempDir Path dir) throws Exception {
        List<GameMap> maps = new ArrayList<>(GameMap.COMPETITION);
        maps.add(GameMap.of(MicrortsHome.locate(), unseenMap(dir)));
        UnitTypeTable utt = new UnitTypeTable();
        Specialists specialists = Specialists.shipped();
        for (GameMap map : maps) {
            for (Seat seat : Seat.values()) {
                JointPPOBot bot = new JointPPOBot(utt);
                PrintStream err = System.err;
                ByteArrayOutputStream log = new ByteArrayOutputStream();
                Match.Result r;
                try {
                    System.setErr(new PrintStream(log, true));
                    r = Match.playFrom(seat, MicrortsHome.locate(), map, utt, bot, new POWorkerRush(utt), CYCLES);
                } finally {
                    System.setErr(err);
                    bot.close();
                }
                String what = map.name() + " as " + seat;
                assertEquals(-1, r.crashed(), what + ": " + r.crash());
                String said = log.toString();
                // The default model is the 10x10 one: every map here is played by its specialist
                // where the committed index has one (models/specialists.txt), else by the fallback.
                String size = map.width() + "x" + map.height();
                String expected = specialists.forMap(MapFingerprint.of(PhysicalGameState.load(
                        MicrortsHome.locate().resolve(map.path()).toString(), utt)))
                        .map(s -> "playing " + size + " with " + s.model() + " (the specialist for " + s.map()
                                + s.temperature().map(t -> ", at temperature " + t).orElse("") + ")")
                        .orElse("playing " + size + " with microrts-gridnet-10x10.safetensors (the size-free fallback");
                assertTrue(said.contains(expected), what + ": " + said);
                assertEquals(1, said.split("JointPPOBot: playing", -1).length - 1, what + ": said once: " + said);
                List<Long> ours = r.getActionNanos().get(seat.player());
                long max = ours.stream().mapToLong(Long::longValue).max().orElse(0);
                System.out.printf("%s: %d cycles, getAction max %.1f ms%n", what, r.cycles(), max / 1e6);
            }
        }
    }

    /**
     * Out of time at once (a budget of 0 ms), every unit chooses from one pass on the state as it
     * stands: the bot still plays the largest map and an unseen one, and its units act.
     */
    @Test
    void aBotOutOfTimeLetsItsUnitsChooseFromOnePass(@TempDir Path dir) throws Exception {
        UnitTypeTable utt = new UnitTypeTable();
        String before = System.getProperty(JointPPOBot.BUDGET_PROPERTY);
        System.setProperty(JointPPOBot.BUDGET_PROPERTY, "0");
        try {
            for (GameMap map : List.of(GameMap.parse("(4)BloodBath.scmB"), GameMap.of(MicrortsHome.locate(),
                    unseenMap(dir)))) {
                JointPPOBot bot = new JointPPOBot(utt);
                try {
                    GameState gs = new GameState(PhysicalGameState.load(
                            MicrortsHome.locate().resolve(map.path()).toString(), utt), utt);
                    int acted = 0;
                    for (int cycle = 0; cycle < CYCLES; cycle++) {
                        PlayerAction pa = bot.getAction(0, gs);
                        acted += (int) pa.getActions().stream().filter(ua -> ua.m_b.getType() != UnitAction.TYPE_NONE)
                                .count();
                        gs.issueSafe(pa);
                        gs.cycle();
                    }
                    assertTrue(acted > 0, map.name() + ": its units did something");
                } finally {
                    bot.close();
                }
            }
        } finally {
            if (before == null) {
                System.clearProperty(JointPPOBot.BUDGET_PROPERTY);
            } else {
                System.setProperty(JointPPOBot.BUDGET_PROPERTY, before);
            }
        }
        System.setProperty(JointPPOBot.BUDGET_PROPERTY, "soon");
        try {
            IllegalArgumentException e = assertThrows(IllegalArgumentException.class, () -> new JointPPOBot(utt));
            assertTrue(e.getMessage().contains(JointPPOBot.BUDGET_PROPERTY), e.getMessage());
        } finally {
            if (before == null) {
                System.clearProperty(JointPPOBot.BUDGET_PROPERTY);
            } else {
                System.setProperty(JointPPOBot.BUDGET_PROPERTY, before);
            }
        }
    }

    @Test
    void mapsAreFoundByNameOrFileWithTheirSizeAndCycleLimit(@TempDir Path dir) throws Exception {
        GameMap nine = GameMap.parse("NoWhereToRun9x8");
        assertEquals(8, nine.height());
        assertEquals(9, nine.width());
        assertEquals(4000, nine.competitionCycles());
        assertEquals(3000, GameMap.parse("basesWorkers8x8A").competitionCycles());
        assertEquals(8000, GameMap.parse("(4)BloodBath.scmB").competitionCycles());
        Path file = unseenMap(dir);
        GameMap unseen = GameMap.parse(file.toString());
        assertEquals(7, unseen.height());
        assertEquals(11, unseen.width());
        assertTrue(Files.isRegularFile(MicrortsHome.locate().resolve(unseen.path())), unseen.path());
        assertEquals(GameMap.BASES_WORKERS_10X10, GameMap.parse("10x10"));
        IllegalArgumentException e = assertThrows(IllegalArgumentException.class,
                () -> GameMap.parse("nowhere.xml"));
        assertTrue(e.getMessage().contains("unknown map `nowhere.xml`"), e.getMessage());
    }

    /** A 7x11 map with a wall across the middle (a gap in it), two bases and a worker a player. */
    static Path unseenMap(Path dir) throws Exception {
        int w = 11;
        int h = 7;
        StringBuilder terrain = new StringBuilder();
        for (int y = 0; y < h; y++) {
            for (int x = 0; x < w; x++) {
                terrain.append(x == 5 && y != 3 ? '1' : '0');
            }
        }
        String[][] units = {
            {"Resource", "-1", "0", "0"}, {"Resource", "-1", "10", "6"},
            {"Base", "0", "1", "1"}, {"Base", "0", "1", "5"}, {"Worker", "0", "2", "3"},
            {"Base", "1", "9", "5"}, {"Base", "1", "9", "1"}, {"Worker", "1", "8", "3"},
        };
        StringBuilder xml = new StringBuilder("<rts.PhysicalGameState width=\"" + w + "\" height=\"" + h + "\">\n");
        xml.append("  <terrain>").append(terrain).append("</terrain>\n  <players>\n");
        for (int p = 0; p < 2; p++) {
            xml.append("    <rts.Player ID=\"").append(p).append("\" resources=\"5\">\n    </rts.Player>\n");
        }
        xml.append("  </players>\n  <units>\n");
        for (int i = 0; i < units.length; i++) {
            String[] u = units[i];
            boolean resource = u[0].equals("Resource");
            xml.append("    <rts.units.Unit type=\"").append(u[0]).append("\" ID=\"").append(i + 10)
                    .append("\" player=\"").append(u[1]).append("\" x=\"").append(u[2]).append("\" y=\"").append(u[3])
                    .append("\" resources=\"").append(resource ? 20 : 0).append("\" hitpoints=\"")
                    .append(u[0].equals("Base") ? 10 : 1).append("\" >\n    </rts.units.Unit>\n");
        }
        xml.append("  </units>\n</rts.PhysicalGameState>\n");
        return Files.writeString(dir.resolve("unseen7x11.xml"), xml.toString());
    }
}
