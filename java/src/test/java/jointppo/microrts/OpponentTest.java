package jointppo.microrts;

import static org.junit.jupiter.api.Assertions.assertEquals;
import static org.junit.jupiter.api.Assertions.assertNotNull;
import static org.junit.jupiter.api.Assertions.assertThrows;
import static org.junit.jupiter.api.Assertions.assertTrue;

import java.nio.file.Files;
import java.nio.file.Path;

import org.junit.jupiter.api.Test;
import org.junit.jupiter.api.io.TempDir;

import ai.core.AI;
import rts.GameState;
import rts.PhysicalGameState;
import rts.units.UnitTypeTable;

/** Every bot gym-microrts 0.3.2 ships can be named, built and asked for an action. */
class OpponentTest {
    @Test
    void everyKnownBotBuildsAndChoosesAnAction() throws Exception {
        UnitTypeTable utt = new UnitTypeTable();
        GameState gs = new GameState(PhysicalGameState.load(
                MicrortsHome.locate().resolve(GameMap.BASES_WORKERS_10X10.path()).toString(), utt), utt);
        assertEquals(23, Opponent.knownNames().size());
        for (String name : Opponent.knownNames()) {
            AI bot = Opponent.parse(name).create(utt);
            assertNotNull(bot.getAction(1, gs.clone()), name);
        }
    }

    @Test
    void namesAreCaseAndPunctuationFreeAndClassNamesWork() {
        assertEquals(Opponent.COACAI, Opponent.parse("CoacAI"));
        assertEquals(Opponent.COACAI, Opponent.parse("coac"));
        assertEquals(Opponent.COACAI, Opponent.parse("ai.coac.CoacAI"));
        assertEquals(Opponent.parse("workerrushplusplus"), Opponent.parse("Worker-Rush-Plus-Plus"));
        assertEquals(Opponent.parse("droplet"), Opponent.parse("GNS.Droplet"));
        assertEquals(Opponent.RANDOM_BIASED, Opponent.parse("RandomBiasedAI"));
        // A bot the list does not name, by class: microRTS's uniform random bot.
        assertEquals("ai.RandomAI", Opponent.parse("ai.RandomAI").cliName());
    }

    @Test
    void unknownNamesAndNonBotsAreRefusedNamingTheChoices() {
        var e = assertThrows(IllegalArgumentException.class, () -> Opponent.parse("nobody"));
        assertTrue(e.getMessage().contains("coacai") && e.getMessage().contains("nobody"), e.getMessage());
        e = assertThrows(IllegalArgumentException.class, () -> Opponent.parse("java.lang.String"));
        assertTrue(e.getMessage().contains("not a microRTS AI"), e.getMessage());
    }

    @Test
    void aModelFileIsAnOpponentThatPlaysEitherSeat(@TempDir Path dir) throws Exception {
        String model = TestAgents.committedModel().toString();
        Opponent self = Opponent.parse(model);
        assertEquals(model, self.cliName());
        assertEquals(self, Opponent.parse(TestAgents.committedModel().toAbsolutePath().toString()));
        // The model against itself: either seat, the board turned for player 1.
        UnitTypeTable utt = new UnitTypeTable();
        Match.Result r = Match.playTimed(MicrortsHome.locate(), GameMap.BASES_WORKERS_10X10, utt, self.create(utt),
                self.create(utt), 300);
        assertEquals(-1, r.crashed(), "a crash: " + r.crash());
        assertEquals(300, r.getActionNanos().get(1).size());
        var e = assertThrows(IllegalArgumentException.class,
                () -> Opponent.parse(dir.resolve("missing.safetensors").toString()));
        assertTrue(e.getMessage().contains("no such model file"), e.getMessage());
        Path notAModel = Files.writeString(dir.resolve("notes.safetensors"), "not a model");
        e = assertThrows(IllegalArgumentException.class, () -> Opponent.parse(notAModel.toString()));
        assertTrue(e.getMessage().contains("opponent `" + notAModel + "`"), e.getMessage());
    }
}
