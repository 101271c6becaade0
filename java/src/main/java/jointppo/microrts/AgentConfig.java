package jointppo.microrts;

import java.io.IOException;
import java.io.InputStream;
import java.io.UncheckedIOException;
import java.nio.charset.StandardCharsets;
import java.util.ArrayList;
import java.util.List;

/**
 * The agent config for a map, or for the {@link Canvas} of several: the paper's preset
 * (configs/paper-microrts.toml, on the class path) with the observation size, the source-cell
 * head and the CNN's input shape set for it.
 */
public final class AgentConfig {
    private AgentConfig() {}

    /** The text of configs/paper-microrts.toml. */
    public static String paperPreset() {
        try (InputStream in = AgentConfig.class.getResourceAsStream("/paper-microrts.toml")) {
            if (in == null) {
                throw new IllegalStateException("paper-microrts.toml is not on the class path");
            }
            return new String(in.readAllBytes(), StandardCharsets.UTF_8);
        } catch (IOException e) {
            throw new UncheckedIOException(e);
        }
    }

    /**
     * Separate 256-256 ReLU MLPs over the 27 one-hot planes, in place of the preset's CNN:
     * {@link Train}'s default network ({@code --network mlp}; {@code --network cnn} keeps the
     * preset's CNN), the network of the committed model and of the microRTS experiments, and
     * what the tests train (cheaper on a CPU).
     */
    public static final String MLP = "network={ kind = \"mlp\", hidden = [256, 256], activation = \"relu\" }";

    /**
     * The gridnet ({@code --network gridnet}): a fully convolutional encoder-decoder as
     * Gym-μRTS's, giving each cell its own logits, so that its model plays any map size
     * ({@link jointppo.Policy#forMap}).
     */
    public static List<String> gridnet(Canvas canvas) {
        return List.of(
                "network={ kind = \"gridnet\", obs_shape = [" + ObservationEncoder.CHANNELS + ", " + canvas.height()
                        + ", " + canvas.width() + "] }",
                "action.per_entity_logits=true");
    }

    /**
     * The gridnet on maps of several sizes, each zero-padded at the bottom and right to the
     * canvas: it reads every observation at its own map's extent, as if unpadded (after {@link
     * #gridnet}, whose table it amends).
     */
    public static final String PADDED = "network.padded=true";

    /** What a gridnet on {@code maps} adds after its table: {@link #PADDED} where they differ in size. */
    public static List<String> padding(List<GameMap> maps) {
        return GameMap.oneSize(maps) ? List.of() : List.of(PADDED);
    }

    /** Overrides that fit the preset to {@code canvas} and {@code numEnvs} environments. */
    public static List<String> forMap(Canvas canvas, int numEnvs) {
        List<String> o = new ArrayList<>();
        o.add("num_envs=" + numEnvs);
        o.addAll(mapSizes(canvas));
        return o;
    }

    /**
     * The sizes that follow from the canvas (a map's own size, or the largest of several): the
     * observation size, the source-cell head and the convolutional networks' input shape (what a
     * gridnet changes to move to another map).
     */
    public static List<String> mapSizes(Canvas canvas) {
        StringBuilder heads = new StringBuilder("action.heads=[" + canvas.cells());
        for (int h : ActionMasks.PARAMETER_HEADS) {
            heads.append(", ").append(h);
        }
        return List.of(
                "obs_dim=" + canvas.obsDim(),
                heads.append("]").toString(),
                "network.obs_shape=[" + ObservationEncoder.CHANNELS + ", " + canvas.height() + ", " + canvas.width()
                        + "]");
    }
}
