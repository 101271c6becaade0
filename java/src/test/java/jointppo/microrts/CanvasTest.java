package jointppo.microrts;

import static org.junit.jupiter.api.Assertions.assertArrayEquals;
import static org.junit.jupiter.api.Assertions.assertEquals;
import static org.junit.jupiter.api.Assertions.assertFalse;
import static org.junit.jupiter.api.Assertions.assertThrows;
import static org.junit.jupiter.api.Assertions.assertTrue;

import java.util.HashSet;
import java.util.List;
import java.util.Set;

import org.junit.jupiter.api.Test;

/**
 * A map's cells on the canvas and back, from both seats and on maps that are not square: the
 * seat turns within the map, the map sits at the canvas's top-left corner, and observations and
 * masks written there leave the rest of the canvas zero.
 */
class CanvasTest {
    /** The canvas of 8x8, 16x16 and a 5-row by 11-column map: 16 rows by 16 columns. */
    private static final Canvas CANVAS = Canvas.of(List.of(GameMap.BASES_WORKERS_8X8, GameMap.BASES_WORKERS_16X16,
            new GameMap("wide", "maps/wide.xml", 5, 11)));

    @Test
    void theCanvasIsTheLargestHeightByTheLargestWidth() {
        assertEquals(new Canvas(16, 16), CANVAS);
        Canvas c = Canvas.of(List.of(new GameMap("tall", "t.xml", 9, 4), new GameMap("wide", "w.xml", 5, 11)));
        assertEquals(9, c.height());
        assertEquals(11, c.width());
        assertEquals(99, c.cells());
        assertEquals(27 * 99, c.obsDim());
        assertEquals(79 * 99, c.maskLen());
        assertEquals(Canvas.of(GameMap.BASES_WORKERS_10X10), new Canvas(10, 10));
        assertThrows(IllegalArgumentException.class, () -> new Canvas(0, 3));
    }

    @Test
    void everyCellOfAMapGoesToItsOwnCanvasCellAndBackFromEitherSeat() {
        Canvas canvas = new Canvas(9, 11);
        for (int[] size : new int[][] {{9, 11}, {5, 11}, {9, 4}, {3, 7}, {1, 1}}) {
            int h = size[0];
            int w = size[1];
            for (Seat seat : Seat.values()) {
                Set<Integer> placed = new HashSet<>();
                for (int cell = 0; cell < h * w; cell++) {
                    int seen = seat.cell(cell, h * w);
                    int onCanvas = canvas.place(seen, w);
                    // Within the map's corner: row y, column x of the seat's view.
                    assertEquals(seen / w, onCanvas / canvas.width(), "row of " + cell);
                    assertEquals(seen % w, onCanvas % canvas.width(), "column of " + cell);
                    assertTrue(placed.add(onCanvas), "two cells on canvas cell " + onCanvas);
                    assertEquals(cell, seat.cell(canvas.own(onCanvas, h, w), h * w), "back to the board");
                }
                // The turned seat's view of the board's first cell is the map's last.
                int last = canvas.place(seat.cell(0, h * w), w);
                assertEquals(seat.turned() ? (h - 1) * canvas.width() + w - 1 : 0, last, seat + " on " + w + "x" + h);
            }
        }
    }

    @Test
    void aCellOutsideTheMapIsRefused() {
        Canvas canvas = new Canvas(9, 11);
        for (int padding : new int[] {4, 10, 5 * 11, 9 * 11 - 1, -1, 9 * 11}) {
            IllegalArgumentException e = assertThrows(IllegalArgumentException.class,
                    () -> canvas.own(padding, 5, 4));
            assertTrue(e.getMessage().contains("outside the 4x5 map"), e.getMessage());
        }
        IllegalArgumentException e = assertThrows(IllegalArgumentException.class,
                () -> canvas.checkFits("map big", 10, 4));
        assertTrue(e.getMessage().contains("map big (4x10) does not fit on the 11x9 canvas"), e.getMessage());
    }

    @Test
    void observationsAndMasksSitInTheCornerAndAreZeroElsewhere() {
        int h = 3;
        int w = 5;
        Canvas canvas = new Canvas(4, 7);
        // Every raw plane 0 but the type plane: a worker (type 4) at board (1, 4), nothing elsewhere.
        int[][][] raw = new int[5][h][w];
        raw[3][1][4] = 4;
        int[] unit = new int[ActionMasks.UNIT_MASK];
        unit[6] = 1; // move up
        for (Seat seat : Seat.values()) {
            float[] obs = new float[canvas.obsDim() + 2];
            java.util.Arrays.fill(obs, 7f);
            ObservationEncoder.encode(raw, seat, canvas, obs, 1);
            assertEquals(7f, obs[0], "before the offset");
            assertEquals(7f, obs[obs.length - 1], "past the observation");
            int worker = canvas.place(seat.cell(1 * w + 4, h * w), w);
            for (int c = 0; c < canvas.cells(); c++) {
                boolean inMap = c / canvas.width() < h && c % canvas.width() < w;
                int ones = 0;
                for (int ch = 0; ch < ObservationEncoder.CHANNELS; ch++) {
                    ones += obs[1 + ch * canvas.cells() + c] == 1f ? 1 : 0;
                }
                assertEquals(inMap ? 5 : 0, ones, seat + ": one-hot groups set at canvas cell " + c);
            }
            // The type group starts at channel 5 + 5 + 3: the worker's type 4 there, type 0 elsewhere.
            assertEquals(1f, obs[1 + (13 + 4) * canvas.cells() + worker], seat + ": the worker");

            boolean[] mask = new boolean[canvas.maskLen()];
            java.util.Arrays.fill(mask, true);
            ActionMasks.write(mask, 0, canvas, h, w, new int[] {1 * w + 4}, new int[][] {unit.clone()}, seat);
            for (int c = 0; c < canvas.cells(); c++) {
                assertEquals(c == worker, mask[c], seat + ": location mask at " + c);
                boolean[] entries = new boolean[ActionMasks.UNIT_MASK];
                System.arraycopy(mask, canvas.cells() + c * ActionMasks.UNIT_MASK, entries, 0, entries.length);
                boolean[] expected = new boolean[ActionMasks.UNIT_MASK];
                if (c == worker) {
                    expected[seat.turned() ? 8 : 6] = true; // up turns to down
                }
                assertArrayEquals(expected, entries, seat + ": unit mask at " + c);
            }
            assertFalse(mask[canvas.cells() - 1], "padding stays false");
        }
    }
}
