package jointppo.microrts;

import static org.junit.jupiter.api.Assertions.assertTrue;

import java.nio.file.Files;
import java.nio.file.Path;
import java.util.ArrayList;
import java.util.List;

import jointppo.Agent;

/** Agents for microRTS tests: the paper's preset fitted to a map (MLP network), and the committed model. */
public final class TestAgents {
    private TestAgents() {}

    static Agent untrained(GameMap map, int envs, String... extra) {
        List<String> o = new ArrayList<>(AgentConfig.forMap(Canvas.of(map), envs));
        o.add(AgentConfig.MLP);
        o.addAll(List.of(extra));
        return Agent.create(AgentConfig.paperPreset(), o.toArray(new String[0]));
    }

    /** The committed 10x10 model (models/, or the {@code jointppo.models} folder). */
    public static Path committedModel() {
        Path model = Path.of(System.getProperty("jointppo.models", "../models"))
                .resolve("microrts-10x10-coacai.safetensors");
        assertTrue(Files.isRegularFile(model), "no committed model at " + model);
        return model;
    }
}
