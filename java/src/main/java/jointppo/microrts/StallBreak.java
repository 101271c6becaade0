package jointppo.microrts;

import java.util.Arrays;

import rts.GameState;
import rts.units.Unit;

/**
 * What {@link JointPPOBot} does when a game has stalled: after {@code cycles} cycles in which
 * no unit was made or lost and no hitpoint changed (units walking about or gathering do not
 * count: neither ends a game), it samples at {@code temperature} until something changes;
 * {@code cycles} 0 never.
 *
 * <p>Why: the policy learned on busy boards. Left with a few units against a bot that has
 * stopped attacking (WorkerRush's last workers once the resources are gone), it can walk them
 * about for thousands of cycles without striking a blow, and the game ends a draw at the cycle
 * limit. Hotter sampling breaks such a walk within a few hundred cycles; on busy boards
 * something changes every few cycles, so it never applies there.
 */
public record StallBreak(int cycles, float temperature) {
    /** Never: the bot samples at its own temperature throughout. */
    public static final StallBreak OFF = new StallBreak(0, 1f);
    /**
     * 300 cycles, then temperature 3: picked on screening games as player 0 against WorkerRush
     * (seeds 21 to 23, models/README.md): on seed 23's 100 games 73 wins and 5 draws against 65
     * and 10 without; temperature 2 broke no walks.
     */
    public static final StallBreak DEFAULT = new StallBreak(300, 3f);

    public StallBreak {
        if (cycles < 0) {
            throw new IllegalArgumentException("a stall lasts 0 (never break) or more cycles, got " + cycles);
        }
        if (!(temperature >= 1e-4f && temperature <= 1e4f)) {
            throw new IllegalArgumentException("a stall's temperature must be between 1e-4 and 1e4, got " + temperature);
        }
    }

    /**
     * {@code CYCLES:TEMPERATURE} (e.g. {@code 300:3}) or {@code off}; {@code option} names the
     * option or property in the error.
     */
    public static StallBreak parse(String text, String option) {
        String t = text.trim();
        if (t.equals("off")) {
            return OFF;
        }
        String[] parts = t.split(":", -1);
        try {
            if (parts.length == 2) {
                return new StallBreak(Integer.parseInt(parts[0].trim()), Float.parseFloat(parts[1].trim()));
            }
        } catch (NumberFormatException e) {
            // the message below says what was expected
        } catch (IllegalArgumentException e) {
            throw new IllegalArgumentException(option + " " + text + ": " + e.getMessage(), e);
        }
        throw new IllegalArgumentException(option + " takes CYCLES:TEMPERATURE (e.g. " + DEFAULT.text()
                + ") or off, got `" + text + "`");
    }

    /** The form {@link #parse} reads. */
    public String text() {
        return cycles == 0 ? "off" : cycles + ":" + temperature;
    }

    /** One game's watch for a stall under this rule. */
    Watch watch() {
        return new Watch(cycles);
    }

    /** How long a game has gone without a change, one game at a time (a state earlier in time starts a new game). */
    static final class Watch {
        private final int cycles;
        private long[] lastSeen;
        private int changedAt;
        private int lastTime = -1;

        private Watch(int cycles) {
            this.cycles = cycles;
        }

        /** Whether {@code gs} is at least {@code cycles} cycles past the last change seen. */
        boolean stalled(GameState gs) {
            long[] now = signature(gs);
            if (lastSeen == null || gs.getTime() < lastTime || !Arrays.equals(now, lastSeen)) {
                lastSeen = now;
                changedAt = gs.getTime();
            }
            lastTime = gs.getTime();
            return cycles > 0 && gs.getTime() - changedAt >= cycles;
        }

        /** Forgets the game: the next state seen is a change. */
        void reset() {
            lastSeen = null;
            lastTime = -1;
        }

        /** Every unit's id and hitpoints: positions and resources left out. */
        private static long[] signature(GameState gs) {
            var units = gs.getPhysicalGameState().getUnits();
            long[] s = new long[units.size()];
            int k = 0;
            for (Unit u : units) {
                s[k++] = (u.getID() << 20) ^ u.getHitPoints();
            }
            return s;
        }
    }
}
