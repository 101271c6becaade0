package jointppo.microrts;

import static org.junit.jupiter.api.Assertions.assertTrue;

import java.nio.file.Path;

import org.junit.jupiter.api.Test;

import ai.coac.CoacAI;
import rts.units.UnitTypeTable;

/**
 * The committed model (models/), playing as it is deployed (sampling at the bot's default
 * temperature, microRTS's game loop, a fresh CoacAI each game), must beat CoacAI 9 times in 10
 * from each seat.
 */
class TrainedModelTest {
    private static final int GAMES = 10;

    @Test
    void theCommittedModelBeatsCoacAIFromBothSeats() throws Exception {
        Path model = TestAgents.committedModel();
        UnitTypeTable utt = new UnitTypeTable();
        JointPPOBot bot = new JointPPOBot(utt, model, JointPPOBot.DEFAULT_TEMPERATURE);
        StringBuilder tally = new StringBuilder();
        boolean ok = true;
        try {
            for (Seat seat : Seat.values()) {
                GameRecord record = new GameRecord(GAMES);
                for (int g = 0; g < GAMES; g++) {
                    Match.Result r = Match.playFrom(seat, MicrortsHome.locate(), GameMap.BASES_WORKERS_10X10, utt,
                            bot, new CoacAI(utt), 5000);
                    record.record(r.outcomeFor(seat.player()));
                }
                ok &= record.wins() >= GAMES * 9 / 10;
                tally.append(String.format("as player %d: won %d of %d (%d lost, %d drawn); ", seat.player(),
                        record.wins(), GAMES, record.losses(), record.draws()));
            }
        } finally {
            bot.close();
        }
        assertTrue(ok, tally.toString());
    }
}
