package jointppo.microrts;

import java.util.List;

/**
 * The grid a run's observations and masks are laid out on: {@code height x width} cells, as
 * large as the largest map in each direction, so that one agent (a gridnet) trains on maps of
 * several sizes at once. A map sits at the canvas's top-left corner: its cell {@code (y, x)}
 * (after its seat's turn, which stays within the map) is canvas cell {@code y * width + x};
 * the canvas's other cells are padding, zero in observations and false in masks.
 *
 * @param height rows of cells
 * @param width  columns of cells
 */
public record Canvas(int height, int width) {
    public Canvas {
        if (height < 1 || width < 1) {
            throw new IllegalArgumentException("a canvas needs at least one row and column, not " + width + "x" + height);
        }
    }

    /** The canvas of one map: the map itself, no padding. */
    public static Canvas of(GameMap map) {
        return new Canvas(map.height(), map.width());
    }

    /** The smallest canvas that holds every one of {@code maps}: their largest height by their largest width. */
    public static Canvas of(List<GameMap> maps) {
        return new Canvas(maps.stream().mapToInt(GameMap::height).max().orElseThrow(),
                maps.stream().mapToInt(GameMap::width).max().orElseThrow());
    }

    public int cells() {
        return height * width;
    }

    /** Values per encoded observation ({@link ObservationEncoder}) on this canvas. */
    public int obsDim() {
        return ObservationEncoder.size(height, width);
    }

    /** Mask entries per environment ({@link ActionMasks}) on this canvas. */
    public int maskLen() {
        return ActionMasks.size(cells());
    }

    /** Refuses a {@code mapHeight x mapWidth} map ({@code what} names it) where it does not fit on this canvas. */
    public void checkFits(String what, int mapHeight, int mapWidth) {
        if (mapHeight > height || mapWidth > width) {
            throw new IllegalArgumentException(what + " (" + mapWidth + "x" + mapHeight + ") does not fit on the "
                    + width + "x" + height + " canvas");
        }
    }

    /** The canvas cell of cell {@code cell} ({@code y * mapWidth + x}) of a map {@code mapWidth} cells wide. */
    public int place(int cell, int mapWidth) {
        return cell / mapWidth * width + cell % mapWidth;
    }

    /**
     * The cell ({@code y * mapWidth + x}) of a {@code mapHeight x mapWidth} map at canvas cell
     * {@code cell}; refused where {@code cell} is padding (outside the map).
     */
    public int own(int cell, int mapHeight, int mapWidth) {
        int y = cell / width;
        int x = cell % width;
        if (cell < 0 || y >= mapHeight || x >= mapWidth) {
            throw new IllegalArgumentException("canvas cell " + cell + " of " + width + "x" + height
                    + " is outside the " + mapWidth + "x" + mapHeight + " map at its corner");
        }
        return y * mapWidth + x;
    }
}
