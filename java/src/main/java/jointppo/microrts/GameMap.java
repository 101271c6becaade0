package jointppo.microrts;

import java.nio.file.Files;
import java.nio.file.Path;
import java.util.List;
import java.util.stream.Stream;

import rts.PhysicalGameState;
import rts.units.UnitTypeTable;

/**
 * A microRTS map, as a path under the microRTS home (gym-microrts' layout) and its size: the
 * maps of the paper's runs (10x10, 16x16) and the same layout at 8x8 and 12x12, the eight public
 * maps of the IEEE microRTS competition ({@link #COMPETITION}), or any map file ({@link #parse}).
 *
 * @param name   what {@code --map} calls it ({@code 10x10}, {@code basesWorkers8x8A}, a file's name)
 * @param path   the map file, relative to the microRTS home
 * @param height rows of cells
 * @param width  columns of cells
 */
public record GameMap(String name, String path, int height, int width) {
    public static final GameMap BASES_WORKERS_8X8 = new GameMap("8x8", "maps/8x8/basesWorkers8x8.xml", 8, 8);
    public static final GameMap BASES_WORKERS_10X10 = new GameMap("10x10", "maps/10x10/basesWorkers10x10.xml", 10, 10);
    public static final GameMap BASES_WORKERS_12X12 = new GameMap("12x12", "maps/12x12/basesWorkers12x12.xml", 12, 12);
    public static final GameMap BASES_WORKERS_16X16 = new GameMap("16x16", "maps/16x16/basesWorkers16x16.xml", 16, 16);

    /** The basesWorkers layout at the four sizes training uses. */
    private static final List<GameMap> BASES_WORKERS = List.of(BASES_WORKERS_8X8, BASES_WORKERS_10X10,
            BASES_WORKERS_12X12, BASES_WORKERS_16X16);

    /**
     * The competition's eight public maps (three of them come from gym-microrts 0.4.3, see
     * scripts/setup), in the order of its results tables.
     */
    public static final List<GameMap> COMPETITION = List.of(
            new GameMap("basesWorkers8x8A", "maps/8x8/basesWorkers8x8A.xml", 8, 8),
            new GameMap("FourBasesWorkers8x8", "maps/8x8/FourBasesWorkers8x8.xml", 8, 8),
            new GameMap("NoWhereToRun9x8", "maps/competition/NoWhereToRun9x8.xml", 8, 9),
            new GameMap("basesWorkers16x16A", "maps/16x16/basesWorkers16x16A.xml", 16, 16),
            new GameMap("TwoBasesBarracks16x16", "maps/16x16/TwoBasesBarracks16x16.xml", 16, 16),
            new GameMap("DoubleGame24x24", "maps/competition/DoubleGame24x24.xml", 24, 24),
            new GameMap("BWDistantResources32x32", "maps/competition/BWDistantResources32x32.xml", 32, 32),
            new GameMap("(4)BloodBath.scmB", "maps/BroodWar/(4)BloodBath.scmB.xml", 64, 64));

    /** The basesWorkers maps of the four training sizes. */
    public static List<GameMap> values() {
        return BASES_WORKERS;
    }

    public int cells() {
        return height * width;
    }

    /**
     * The competition's cycle limit for a map of this size: 3000 up to 8x8, 4000 up to 16x16,
     * 5000 up to 24x24, 6000 up to 32x32, 8000 beyond.
     */
    public int competitionCycles() {
        int side = Math.max(height, width);
        return side <= 8 ? 3000 : side <= 16 ? 4000 : side <= 24 ? 5000 : side <= 32 ? 6000 : 8000;
    }

    /**
     * A map by name ({@code 8x8}, {@code 10x10}, {@code 12x12}, {@code 16x16}, a competition map's
     * name such as {@code basesWorkers8x8A}, a basesWorkers file's name), or any map file: a path
     * relative to the microRTS home ({@code maps/24x24/basesWorkers24x24.xml}) or to the working
     * directory, or absolute. A file's size is read from it.
     */
    public static GameMap parse(String name) {
        var known = Stream.concat(BASES_WORKERS.stream(), COMPETITION.stream())
                .filter(m -> m.name.equals(name) || m.path.endsWith("/" + name + ".xml") || m.path.equals(name))
                .findFirst();
        if (known.isPresent()) {
            return known.get();
        }
        Path home = MicrortsHome.locate();
        Path file = Stream.of(Path.of(name), home.resolve(name)).filter(Files::isRegularFile).findFirst()
                .orElseThrow(() -> new IllegalArgumentException("unknown map `" + name + "`: not one of "
                        + Stream.concat(BASES_WORKERS.stream(), COMPETITION.stream()).map(GameMap::name).toList()
                        + " and no map file there (a path relative to the microRTS home " + home
                        + " or to the working directory, or absolute)"));
        return of(home, file);
    }

    /**
     * Whether {@code maps} are all of one size; a run on maps of several sizes lays them out on
     * their {@link Canvas}, padded, which only the gridnet reads.
     */
    public static boolean oneSize(List<GameMap> maps) {
        return maps.stream().map(m -> List.of(m.height, m.width)).distinct().count() == 1;
    }

    /** The map in {@code file}, its path made relative to {@code home} (microRTS reads it from there). */
    public static GameMap of(Path home, Path file) {
        PhysicalGameState pgs;
        try {
            pgs = PhysicalGameState.load(file.toString(), new UnitTypeTable());
        } catch (Exception e) {
            throw new IllegalArgumentException("map " + file + " is not a microRTS map: " + e, e);
        }
        String relative = home.toAbsolutePath().normalize().relativize(file.toAbsolutePath().normalize()).toString();
        String fileName = file.getFileName().toString();
        return new GameMap(fileName.endsWith(".xml") ? fileName.substring(0, fileName.length() - 4) : fileName,
                relative, pgs.getHeight(), pgs.getWidth());
    }
}
