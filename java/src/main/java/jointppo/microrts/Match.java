package jointppo.microrts;

import java.nio.file.Path;
import java.util.ArrayList;
import java.util.List;
import java.util.function.Consumer;

import ai.core.AI;
import rts.GameState;
import rts.PhysicalGameState;
import rts.PlayerAction;
import rts.units.UnitTypeTable;

/**
 * One microRTS game between two bots, the way microRTS's own game loop runs it: every cycle both
 * bots choose on the same state, then both actions are issued and the game advances. A bot whose
 * {@code getAction} throws loses the game there, as in microRTS's tournaments.
 */
public final class Match {
    private Match() {}

    /**
     * How a game ended for player 0, and how long each {@code getAction} call took, per player
     * ({@code getActionNanos.get(p)}: one entry per cycle); {@code crashed} is the player whose
     * {@code getAction} threw {@code crash} (and so lost), -1 if neither did.
     */
    public record Result(GameOutcome outcome, int cycles, List<List<Long>> getActionNanos, int crashed,
            Exception crash) {
        /** The outcome for {@code player}. */
        public GameOutcome outcomeFor(int player) {
            if (player == 0 || outcome == GameOutcome.DRAW) {
                return outcome;
            }
            return outcome == GameOutcome.WIN ? GameOutcome.LOSS : GameOutcome.WIN;
        }
    }

    /**
     * Plays {@code player0} against {@code player1} on {@code map} until one side is eliminated
     * or {@code maxCycles} game cycles have passed (a draw); returns the outcome for player 0.
     */
    public static GameOutcome play(Path micrortsHome, GameMap map, UnitTypeTable utt, AI player0, AI player1,
            int maxCycles) throws Exception {
        return playTimed(micrortsHome, map, utt, player0, player1, maxCycles).outcome();
    }

    /** {@link #playTimed} with {@code bot} in {@code seat} and {@code opponent} in the other. */
    public static Result playFrom(Seat seat, Path micrortsHome, GameMap map, UnitTypeTable utt, AI bot,
            AI opponent, int maxCycles) throws Exception {
        return playFrom(seat, micrortsHome, map, utt, bot, opponent, maxCycles, gs -> { });
    }

    /** {@link #playFrom}, {@code watch} seeing the state after every cycle. */
    public static Result playFrom(Seat seat, Path micrortsHome, GameMap map, UnitTypeTable utt, AI bot,
            AI opponent, int maxCycles, Consumer<GameState> watch) throws Exception {
        return seat == Seat.PLAYER_0
                ? playTimed(micrortsHome, map, utt, bot, opponent, maxCycles, watch)
                : playTimed(micrortsHome, map, utt, opponent, bot, maxCycles, watch);
    }

    /** {@link #play}, with the cycle count and every {@code getAction} call's wall time. */
    public static Result playTimed(Path micrortsHome, GameMap map, UnitTypeTable utt, AI player0, AI player1,
            int maxCycles) throws Exception {
        return playTimed(micrortsHome, map, utt, player0, player1, maxCycles, gs -> { });
    }

    /** {@link #playTimed}, {@code watch} seeing the state after every cycle. */
    public static Result playTimed(Path micrortsHome, GameMap map, UnitTypeTable utt, AI player0, AI player1,
            int maxCycles, Consumer<GameState> watch) throws Exception {
        PhysicalGameState pgs = PhysicalGameState.load(micrortsHome.resolve(map.path()).toString(), utt);
        GameState gs = new GameState(pgs, utt);
        AI[] bots = {player0, player1};
        List<List<Long>> nanos = List.of(new ArrayList<>(), new ArrayList<>());
        for (AI bot : bots) {
            bot.reset();
        }
        boolean over = false;
        PlayerAction[] actions = new PlayerAction[2];
        int crashed = -1;
        Exception crash = null;
        while (!over && crashed < 0 && gs.getTime() < maxCycles) {
            for (int p = 0; p < 2 && crashed < 0; p++) {
                long start = System.nanoTime();
                try {
                    actions[p] = bots[p].getAction(p, gs);
                } catch (Exception e) {
                    crashed = p;
                    crash = e;
                }
                nanos.get(p).add(System.nanoTime() - start);
            }
            if (crashed < 0) {
                gs.issueSafe(actions[0]);
                gs.issueSafe(actions[1]);
                over = gs.cycle();
                watch.accept(gs);
            }
        }
        int winner = crashed >= 0 ? 1 - crashed : gs.winner();
        for (AI bot : bots) {
            bot.gameOver(winner);
        }
        GameOutcome outcome = switch (winner) {
            case 0 -> GameOutcome.WIN;
            case 1 -> GameOutcome.LOSS;
            default -> GameOutcome.DRAW;
        };
        return new Result(outcome, gs.getTime(), nanos, crashed, crash);
    }
}
