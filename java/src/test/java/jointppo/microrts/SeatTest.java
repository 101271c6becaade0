package jointppo.microrts;

import static org.junit.jupiter.api.Assertions.assertArrayEquals;
import static org.junit.jupiter.api.Assertions.assertEquals;
import static org.junit.jupiter.api.Assertions.assertNotEquals;
import static org.junit.jupiter.api.Assertions.assertThrows;

import java.util.Arrays;
import java.util.List;
import java.util.Random;

import org.junit.jupiter.api.Test;

import jointppo.Action;
import jointppo.Agent;

/**
 * One model for both seats: on the point-symmetric basesWorkers maps (every {@link GameMap}),
 * player 1's turned view of a game is player 0's view of the mirrored game, so the same actions
 * in both seats keep the two games mirror images of each other.
 */
class SeatTest {
    private static final GameMap MAP = GameMap.BASES_WORKERS_10X10;

    @Test
    void turningIsItsOwnInverseAndMapsDirectionsAndAttacksToTheirOpposites() {
        Random random = new Random(7);
        for (int t = 0; t < 100; t++) {
            int[] mask = random.ints(ActionMasks.UNIT_MASK, 0, 2).toArray();
            int[] turned = mask.clone();
            Seat.PLAYER_1.turnUnitMask(turned);
            Seat.PLAYER_1.turnUnitMask(turned);
            assertArrayEquals(mask, turned);
            Seat.PLAYER_0.turnUnitMask(turned);
            assertArrayEquals(mask, turned);
        }
        // [cell, type, move, harvest, return, produce dir, produce type, attack]
        int[] action = {11, 5, 0, 1, 2, 3, 4, 10}; // attack at dx = -3 + 3, dy = -3 + 1: (0, -2)
        Seat.PLAYER_1.turnAction(action, MAP.cells());
        assertArrayEquals(new int[] {88, 5, 2, 3, 0, 1, 4, 38}, action); // (0, +2) is 24 + 14 = 38
        int[] mask = new int[ActionMasks.UNIT_MASK];
        mask[6 + 0] = 1; // may move up
        mask[29 + 10] = 1; // may attack (0, -2)
        Seat.PLAYER_1.turnUnitMask(mask);
        assertEquals(1, mask[6 + 2], "up is down");
        assertEquals(1, mask[29 + 38], "(0, -2) is (0, +2)");
        assertEquals(2, Arrays.stream(mask).sum());
        assertEquals(List.of(Seat.PLAYER_0, Seat.PLAYER_1), Seat.parse("both", "--side"));
        assertThrows(IllegalArgumentException.class, () -> Seat.parse("2", "--side"));
        assertThrows(IllegalArgumentException.class, () -> Seat.of(-1));
    }

    @Test
    void theSameActionsFromBothSeatsPlayMirroredGamesOnEveryMap() {
        for (GameMap map : GameMap.values()) {
            playMirrored(map);
        }
    }

    private static void playMirrored(GameMap map) {
        // Env 0: the agent as player 0; env 1: as player 1; both against a bot that does nothing.
        try (MicroRtsVecEnv env = new MicroRtsVecEnv(MicrortsHome.locate(), map,
                List.of(Opponent.PASSIVE, Opponent.PASSIVE), List.of(Seat.PLAYER_0, Seat.PLAYER_1), 10_000,
                MicroRtsVecEnv.defaultRewardWeights());
                Agent agent = TestAgents.untrained(map, 1)) {
            agent.setTraining(false);
            int d = env.obsDim();
            int m = env.maskLen();
            Step s = env.reset();
            float[] first = Arrays.copyOfRange(s.obs(), 0, d);
            for (int t = 0; t < 600; t++) {
                float[] obs0 = Arrays.copyOfRange(s.obs(), 0, d);
                assertArrayEquals(obs0, Arrays.copyOfRange(s.obs(), d, 2 * d), map + ": observations at step " + t);
                boolean[] masks0 = Arrays.copyOfRange(s.masks(), 0, m);
                assertArrayEquals(masks0, Arrays.copyOfRange(s.masks(), m, 2 * m), "masks at step " + t);
                Action a = agent.act(obs0, masks0);
                int[] action = new int[MicroRtsVecEnv.SUB_ACTIONS];
                for (int k = 0; k < action.length; k++) {
                    action[k] = a.choice(0, k);
                }
                s = env.step(new int[][] {action, action.clone()});
                assertEquals(s.rewards()[0], s.rewards()[1], "rewards at step " + t);
            }
            assertNotEquals(Arrays.toString(first), Arrays.toString(Arrays.copyOfRange(s.obs(), 0, d)),
                    "the agent did something");
        }
    }
}
