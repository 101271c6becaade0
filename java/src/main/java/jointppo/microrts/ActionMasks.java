package jointppo.microrts;

/**
 * The autoregressive mask of one environment, in the layout the agent's discrete action space
 * reads ({@code autoregressive = true}), on a {@link Canvas} of {@code H x W} cells: the location
 * mask ({@code H*W} entries: the cells holding a unit of ours that can act now), then for every
 * cell the 78-entry mask of the unit there
 * ({@code [type 6 | move 4 | harvest 4 | return 4 | produce dir 4 | produce type 7 | attack 49]},
 * from {@code UnitAction.getValidActionArray}), zeros for cells without a free unit (and for the
 * canvas's padding).
 */
public final class ActionMasks {
    /** Entries of one unit's action mask. */
    public static final int UNIT_MASK = 78;
    /** The heads after the source cell: type, 4 directions, produce type, relative attack cell. */
    public static final int[] PARAMETER_HEADS = {6, 4, 4, 4, 4, 7, 49};

    private ActionMasks() {}

    /** Mask entries per environment on a map of {@code cells} cells. */
    public static int size(int cells) {
        return cells * (1 + UNIT_MASK);
    }

    /**
     * Writes one environment's mask on {@code canvas} ({@link Canvas#maskLen} entries, overwritten)
     * into {@code out[offset ..]} as {@code seat} sees the board: {@code cells[k]} is a free unit's
     * board cell ({@code y * mapWidth + x}) on a {@code mapHeight x mapWidth} map and
     * {@code unitMasks[k]} its 78 entries (0/1), which are turned in place for the turned seat;
     * the canvas's cells outside the map stay false.
     */
    public static void write(boolean[] out, int offset, Canvas canvas, int mapHeight, int mapWidth, int[] cells,
            int[][] unitMasks, Seat seat) {
        canvas.checkFits("the masked map", mapHeight, mapWidth);
        int numCells = canvas.cells();
        java.util.Arrays.fill(out, offset, offset + size(numCells), false);
        for (int k = 0; k < cells.length; k++) {
            int cell = canvas.place(seat.cell(cells[k], mapHeight * mapWidth), mapWidth);
            seat.turnUnitMask(unitMasks[k]);
            out[offset + cell] = true;
            int base = offset + numCells + cell * UNIT_MASK;
            for (int j = 0; j < UNIT_MASK; j++) {
                out[base + j] = unitMasks[k][j] != 0;
            }
        }
    }

    /** {@code player}'s units with no action assigned in {@code gs}, in the engine's order. */
    public static java.util.Set<rts.units.Unit> freeUnits(rts.GameState gs, int player) {
        java.util.Set<rts.units.Unit> free = new java.util.LinkedHashSet<>();
        for (rts.units.Unit u : gs.getPhysicalGameState().getUnits()) {
            if (u.getPlayer() == player && gs.getActionAssignment(u) == null) {
                free.add(u);
            }
        }
        return free;
    }

    /**
     * Each of {@code units}' {@link #UNIT_MASK}-entry masks of valid actions in {@code gs}, as
     * the engine gives them (attacks within a {@code radius x radius} window), board as it is.
     */
    public static int[][] unitMasks(java.util.Collection<rts.units.Unit> units, rts.GameState gs,
            rts.units.UnitTypeTable utt, int radius) {
        return units.stream().map(u -> {
            int[] m = new int[UNIT_MASK];
            rts.UnitAction.getValidActionArray(u, gs, utt, m, radius, 0);
            return m;
        }).toArray(int[][]::new);
    }

    /** The board cells ({@code y * width + x}) of {@code units}, in their order. */
    public static int[] cellsOf(java.util.Collection<rts.units.Unit> units, int width) {
        return units.stream().mapToInt(u -> u.getY() * width + u.getX()).toArray();
    }

    /** The free cells ({@code y * w + x}, ascending) of a location mask {@code [h][w]}. */
    public static int[] freeCells(int[][] locationMask) {
        int w = locationMask[0].length;
        return java.util.stream.IntStream.range(0, locationMask.length * w)
                .filter(c -> locationMask[c / w][c % w] != 0)
                .toArray();
    }
}
