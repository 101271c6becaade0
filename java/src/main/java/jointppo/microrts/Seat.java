package jointppo.microrts;

import java.util.List;

/**
 * Which player the agent plays, and the board as that player sees it. One model serves both
 * seats: player 0 sees the board as it is; player 1 sees it turned 180 degrees, so that on the
 * point-symmetric maps of the paper (basesWorkers10x10, 16x16) its own base is where player 0's
 * is. Turning maps cell {@code c} of an {@code n}-cell map to {@code n - 1 - c}, each direction
 * to its opposite and a relative attack cell {@code (dx, dy)} to {@code (-dx, -dy)}; it is its own
 * inverse, so the same calls carry observations and masks to the agent and actions back.
 */
public enum Seat {
    PLAYER_0(0),
    PLAYER_1(1);

    /** Offsets of the direction fields within a unit's 78-entry mask (move, harvest, return, produce). */
    private static final int[] DIRECTION_MASKS = {6, 10, 14, 18};
    /** Offset of the 49-entry relative attack mask within a unit's mask. */
    private static final int ATTACK_MASK = 29;
    private static final int ATTACK_CELLS = 49;

    private final int player;

    Seat(int player) {
        this.player = player;
    }

    public int player() {
        return player;
    }

    public static Seat of(int player) {
        return switch (player) {
            case 0 -> PLAYER_0;
            case 1 -> PLAYER_1;
            default -> throw new IllegalArgumentException("microRTS has players 0 and 1, not " + player);
        };
    }

    /** The seats a command line's {@code 0}, {@code 1} or {@code both} names ({@code option} for errors). */
    public static List<Seat> parse(String side, String option) {
        return switch (side) {
            case "0" -> List.of(PLAYER_0);
            case "1" -> List.of(PLAYER_1);
            case "both" -> List.of(PLAYER_0, PLAYER_1);
            default -> throw new IllegalArgumentException(option + " must be 0, 1 or both, not `" + side + "`");
        };
    }

    /** True for the seat whose view is turned. */
    public boolean turned() {
        return this == PLAYER_1;
    }

    /** The cell this seat sees (or means) for board cell {@code cell} of a {@code cells}-cell map. */
    public int cell(int cell, int cells) {
        return turned() ? cells - 1 - cell : cell;
    }

    /** Turns one unit's 78-entry action mask in place (directions, attack cells). */
    public void turnUnitMask(int[] mask) {
        if (!turned()) {
            return;
        }
        for (int base : DIRECTION_MASKS) {
            swap(mask, base, base + 2);
            swap(mask, base + 1, base + 3);
        }
        for (int i = 0; i < ATTACK_CELLS / 2; i++) {
            swap(mask, ATTACK_MASK + i, ATTACK_MASK + ATTACK_CELLS - 1 - i);
        }
    }

    /**
     * Turns one 8-entry action ({@code [cell, type, move, harvest, return, produce dir, produce
     * type, attack]}) between this seat's view and the board, in place.
     */
    public void turnAction(int[] action, int cells) {
        if (!turned()) {
            return;
        }
        action[0] = cells - 1 - action[0];
        for (int k = 2; k <= 5; k++) {
            action[k] = (action[k] + 2) % 4;
        }
        action[7] = ATTACK_CELLS - 1 - action[7];
    }

    private static void swap(int[] a, int i, int j) {
        int t = a[i];
        a[i] = a[j];
        a[j] = t;
    }
}
