package jointppo.microrts;

import static org.junit.jupiter.api.Assertions.assertEquals;
import static org.junit.jupiter.api.Assertions.assertNotEquals;
import static org.junit.jupiter.api.Assertions.assertThrows;
import static org.junit.jupiter.api.Assertions.assertTrue;

import java.nio.file.Files;
import java.nio.file.Path;
import java.util.HashSet;
import java.util.Optional;
import java.util.Set;

import org.junit.jupiter.api.Test;

import ai.abstraction.partialobservability.POWorkerRush;
import jointppo.BuildTree;
import rts.GameState;
import rts.PhysicalGameState;
import rts.PlayerAction;
import rts.ResourceUsage;
import rts.units.UnitTypeTable;

/**
 * Specialists: a map is known from inside a game by its fingerprint (size, walls, bases and
 * resources), the same at every cycle and different for each competition map; the bot plays a
 * map's specialist there (moved to the map's size where it was trained on another) and its own
 * model or fallback elsewhere, each at its own temperature where the index gives one (unless the
 * system property sets one for all); a bad index is refused naming its line; the committed
 * index names models that exist.
 */
class SpecialistsTest {
    private static final UnitTypeTable UTT = new UnitTypeTable();

    private static PhysicalGameState load(GameMap map) throws Exception {
        return PhysicalGameState.load(MicrortsHome.locate().resolve(map.path()).toString(), UTT);
    }

    @Test
    void everyCompetitionMapHasItsOwnFingerprintWhichAGameKeeps() throws Exception {
        Set<String> seen = new HashSet<>();
        for (GameMap map : GameMap.COMPETITION) {
            // basesWorkers8x8A and 16x16A are 0.3.2's basesWorkers8x8 and 16x16 byte for byte.
            assertTrue(seen.add(MapFingerprint.of(load(map))), map.name() + " shares its fingerprint");
        }
        GameMap map = GameMap.parse("basesWorkers16x16A");
        String start = MapFingerprint.of(load(map));
        assertEquals(start, MapFingerprint.of(load(map)));
        GameState gs = new GameState(load(map), UTT);
        POWorkerRush[] rushes = {new POWorkerRush(UTT), new POWorkerRush(UTT)};
        for (int cycle = 0; cycle < 200; cycle++) {
            for (int p = 0; p < 2; p++) {
                PlayerAction pa = rushes[p].getAction(p, gs);
                gs.issueSafe(pa);
            }
            gs.cycle();
        }
        assertEquals(start, MapFingerprint.of(gs.getPhysicalGameState()), "workers moving leave the map's fingerprint");
        assertNotEquals(start, MapFingerprint.of(load(GameMap.parse("TwoBasesBarracks16x16"))));
    }

    @Test
    void theBotPlaysTheSpecialistOnItsMapAndItsOwnModelsElsewhere() throws Exception {
        GameMap special = GameMap.parse("basesWorkers8x8A");
        // The same gridnet listed for a map of another size too (as one trained on several maps' canvas).
        GameMap other = GameMap.parse("NoWhereToRun9x8");
        Specialists one = Specialists.parse(MapFingerprint.of(load(special))
                + " microrts-gridnet-8x8A.safetensors basesWorkers8x8A  # the transfer run\n"
                + MapFingerprint.of(load(other)) + " microrts-gridnet-8x8A.safetensors NoWhereToRun9x8\n", "test index");
        Path model = BuildTree.root().orElseThrow().resolve(JointPPOBot.DEFAULT_MODEL);
        for (Seat seat : Seat.values()) {
            assertEquals(" with microrts-gridnet-8x8A.safetensors (the specialist for basesWorkers8x8A)",
                    choiceOn(special, seat, new JointPPOBot(UTT, model, 0.2f, StallBreak.DEFAULT, one)));
            assertEquals(" with microrts-gridnet-8x8A.safetensors (the specialist for NoWhereToRun9x8)",
                    choiceOn(other, seat, new JointPPOBot(UTT, model, 0.2f, StallBreak.DEFAULT, one)),
                    "moved to its map's size");
            assertTrue(choiceOn(GameMap.parse("FourBasesWorkers8x8"), seat,
                    new JointPPOBot(UTT, model, 0.2f, StallBreak.DEFAULT, one)).contains("the size-free fallback"));
            assertTrue(choiceOn(GameMap.parse("10x10"), seat,
                    new JointPPOBot(UTT, model, 0.2f, StallBreak.DEFAULT, one)).contains("(its own map size)"));
            assertTrue(choiceOn(special, seat, new JointPPOBot(UTT, model, 0.2f, StallBreak.DEFAULT, Specialists.NONE))
                    .contains("the size-free fallback"), "a bot given no specialists plays none");
        }
    }

    @Test
    void aSpecialistPlaysAtItsOwnTemperatureUnlessThePropertySetsOne() throws Exception {
        GameMap special = GameMap.parse("basesWorkers8x8A");
        String line = MapFingerprint.of(load(special)) + " microrts-gridnet-8x8A.safetensors basesWorkers8x8A temperature=0.5";
        Specialists hot = Specialists.parse(line + "\n", "test index");
        assertEquals(Optional.of(0.5f), hot.forMap(MapFingerprint.of(load(special))).orElseThrow().temperature());
        Path model = BuildTree.root().orElseThrow().resolve(JointPPOBot.DEFAULT_MODEL);
        JointPPOBot bot = new JointPPOBot(UTT, model, 0.2f, StallBreak.DEFAULT, hot);
        assertEquals(" with microrts-gridnet-8x8A.safetensors (the specialist for basesWorkers8x8A, at temperature 0.5)",
                choiceOn(special, Seat.PLAYER_0, bot));
        assertEquals(0.5f, bot.playingTemperature());
        JointPPOBot elsewhere = new JointPPOBot(UTT, model, 0.2f, StallBreak.DEFAULT, hot);
        choiceOn(GameMap.parse("10x10"), Seat.PLAYER_0, elsewhere);
        assertEquals(0.2f, elsewhere.playingTemperature(), "the bot's own model plays at the bot's temperature");
        JointPPOBot one = new JointPPOBot(UTT, model, 0.2f, StallBreak.DEFAULT, hot.withoutTemperatures());
        assertEquals(" with microrts-gridnet-8x8A.safetensors (the specialist for basesWorkers8x8A)",
                choiceOn(special, Seat.PLAYER_1, one));
        assertEquals(0.2f, one.playingTemperature());
    }

    @Test
    void preGameAnalysisChoosesAndLoadsTheModelBeforeTheFirstCycle() throws Exception {
        GameMap special = GameMap.parse("basesWorkers8x8A");
        Specialists one = Specialists.parse(MapFingerprint.of(load(special))
                + " microrts-gridnet-8x8A.safetensors basesWorkers8x8A\n", "test index");
        Path model = BuildTree.root().orElseThrow().resolve(JointPPOBot.DEFAULT_MODEL);
        JointPPOBot bot = new JointPPOBot(UTT, model, 0.2f, StallBreak.DEFAULT, one);
        try {
            GameState gs = new GameState(load(special), UTT);
            assertEquals(null, bot.choice());
            bot.preGameAnalysis(gs, 1000);
            String chosen = "8x8 with microrts-gridnet-8x8A.safetensors (the specialist for basesWorkers8x8A)";
            assertEquals(chosen, bot.choice());
            PlayerAction first = bot.getAction(0, gs);
            assertTrue(first.consistentWith(new ResourceUsage(), gs), "the first cycle gives a legal action");
            assertEquals(chosen, bot.choice(), "the first cycle plays the model chosen before it");
        } finally {
            bot.close();
        }
    }

    /** What the bot said plays a short game on {@code map}, after "playing WxH". */
    private static String choiceOn(GameMap map, Seat seat, JointPPOBot bot) throws Exception {
        try {
            Match.Result r = Match.playFrom(seat, MicrortsHome.locate(), map, UTT, bot, new POWorkerRush(UTT), 30);
            assertEquals(-1, r.crashed(), map.name() + ": " + r.crash());
            String choice = bot.choice();
            String size = map.width() + "x" + map.height();
            assertTrue(choice.startsWith(size), choice);
            return choice.substring(size.length());
        } finally {
            bot.close();
        }
    }

    @Test
    void aBadIndexIsRefusedNamingItsLine() {
        IllegalArgumentException e = assertThrows(IllegalArgumentException.class,
                () -> Specialists.parse("# fine\n8x8-0123456789ab model.safetensors\n", "idx"));
        assertTrue(e.getMessage().startsWith("idx line 2: expected `FINGERPRINT MODEL.safetensors MAP_NAME [temperature=T]`"),
                e.getMessage());
        e = assertThrows(IllegalArgumentException.class, () -> Specialists.parse(
                "8x8-0123456789ab a.safetensors m\n8x8-0123456789ab b.safetensors m\n", "idx"));
        assertTrue(e.getMessage().contains("idx line 2: map m (8x8-0123456789ab) already has a specialist, a.safetensors"),
                e.getMessage());
        assertThrows(IllegalArgumentException.class,
                () -> Specialists.parse("8x8-0123456789ab ../x.safetensors m\n", "idx"));
        for (String bad : new String[] {"temperature=hot", "temperature=-1", "temperature=NaN", "temp=0.5"}) {
            e = assertThrows(IllegalArgumentException.class,
                    () -> Specialists.parse("8x8-0123456789ab a.safetensors m " + bad + "\n", "idx"), bad);
            assertTrue(e.getMessage().startsWith("idx line 1: "), e.getMessage());
            assertTrue(e.getMessage().contains("temperature"), e.getMessage());
        }
    }

    @Test
    void theCommittedIndexNamesModelsThatExist() throws Exception {
        Path root = BuildTree.root().orElseThrow();
        Path index = root.resolve(Specialists.INDEX);
        assertTrue(Files.isRegularFile(index), index + " is committed");
        Specialists shipped = Specialists.parse(Files.readString(index), index.toString());
        for (GameMap map : GameMap.COMPETITION) {
            shipped.forMap(MapFingerprint.of(load(map))).ifPresent(s -> {
                assertTrue(Files.isRegularFile(root.resolve("models").resolve(s.model())), s.model());
                assertEquals(map.name(), s.map(), "the index names the map it was trained on");
            });
        }
    }
}
