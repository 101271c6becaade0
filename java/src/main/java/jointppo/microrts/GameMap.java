package jointppo.microrts;

/**
 * The maps of the paper's runs (10x10, 16x16) and the same layout at 8x8 and 12x12 (for a
 * gridnet model, which plays any size), as paths under the microRTS home (gym-microrts' layout).
 */
public enum GameMap {
    BASES_WORKERS_8X8("8x8", "maps/8x8/basesWorkers8x8.xml", 8, 8),
    BASES_WORKERS_10X10("10x10", "maps/10x10/basesWorkers10x10.xml", 10, 10),
    BASES_WORKERS_12X12("12x12", "maps/12x12/basesWorkers12x12.xml", 12, 12),
    BASES_WORKERS_16X16("16x16", "maps/16x16/basesWorkers16x16.xml", 16, 16);

    private final String cliName;
    private final String path;
    private final int height;
    private final int width;

    GameMap(String cliName, String path, int height, int width) {
        this.cliName = cliName;
        this.path = path;
        this.height = height;
        this.width = width;
    }

    /** The map file, relative to the microRTS home. */
    public String path() {
        return path;
    }

    public int height() {
        return height;
    }

    public int width() {
        return width;
    }

    public int cells() {
        return height * width;
    }

    /** {@code 8x8}, {@code 10x10}, {@code 12x12}, {@code 16x16}, or the map's file name ({@code basesWorkers10x10}). */
    public static GameMap parse(String name) {
        for (GameMap m : values()) {
            if (m.cliName.equals(name) || m.path.endsWith("/" + name + ".xml") || m.path.equals(name)) {
                return m;
            }
        }
        throw new IllegalArgumentException("unknown map `" + name + "`; expected one of "
                + java.util.Arrays.stream(values()).map(m -> m.cliName).toList());
    }
}
