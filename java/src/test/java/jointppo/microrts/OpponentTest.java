package jointppo.microrts;

import static org.junit.jupiter.api.Assertions.assertEquals;
import static org.junit.jupiter.api.Assertions.assertNotNull;
import static org.junit.jupiter.api.Assertions.assertThrows;
import static org.junit.jupiter.api.Assertions.assertTrue;

import org.junit.jupiter.api.Test;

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
        assertEquals(21, Opponent.knownNames().size());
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
}
