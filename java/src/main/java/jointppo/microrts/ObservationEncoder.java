package jointppo.microrts;

/**
 * Gym-microRTS 0.3.2's observation: the engine's 5 raw planes {@code [5][h][w]} (hit points,
 * resources, owner, unit type, current action; from {@code GameState.getMatrixObservation})
 * one-hot encoded to 27 planes of sizes {@code [5, 5, 3, 8, 6]}, each raw value clipped to its
 * plane count. Written channel-major {@code [27][H][W]} on a {@link Canvas} of {@code H x W}
 * cells (the map's own size, or a larger one it sits in the corner of, the rest zero), the layout
 * the CNN reads (gym-microrts stores {@code [h][w][27]} and its networks permute it to this).
 */
public final class ObservationEncoder {
    /** One-hot sizes of the five raw planes. */
    public static final int[] PLANE_SIZES = {5, 5, 3, 8, 6};
    public static final int CHANNELS = 27;
    private static final int OWNER = 2;
    private static final int TYPE = 3;
    /** The raw type plane's value for a resource (unit type id 0, plus one). */
    private static final int RESOURCE = 1;

    private ObservationEncoder() {}

    /** Values per encoded observation of an {@code h x w} map. */
    public static int size(int height, int width) {
        return CHANNELS * height * width;
    }

    /**
     * Encodes {@code raw} ({@code [5][h][w]}, as {@code getMatrixObservation} gives it to the
     * seat's player) into {@code out[offset ..]} as {@code seat} sees the board, on {@code canvas}
     * ({@link Canvas#obsDim} values, overwritten; the map's cells turned within the map, then
     * placed on the canvas).
     */
    public static void encode(int[][][] raw, Seat seat, Canvas canvas, float[] out, int offset) {
        int h = raw[0].length;
        int w = raw[0][0].length;
        int hw = h * w;
        canvas.checkFits("the observed map", h, w);
        int canvasCells = canvas.cells();
        java.util.Arrays.fill(out, offset, offset + canvas.obsDim(), 0f);
        int base = 0;
        for (int p = 0; p < PLANE_SIZES.length; p++) {
            int max = PLANE_SIZES[p] - 1;
            for (int y = 0; y < h; y++) {
                int[] row = raw[p][y];
                for (int x = 0; x < w; x++) {
                    int v = Math.max(0, Math.min(max, row[x]));
                    if (p == OWNER && raw[TYPE][y][x] == RESOURCE) {
                        // getMatrixObservation(1) computes a resource's owner (-1 + 1) % 2 + 1 = 1,
                        // "own"; it belongs to nobody, as player 0 sees it.
                        v = 0;
                    }
                    out[offset + (base + v) * canvasCells + canvas.place(seat.cell(y * w + x, hw), w)] = 1f;
                }
            }
            base += PLANE_SIZES[p];
        }
    }
}
