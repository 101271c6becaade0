package jointppo;

import static org.junit.jupiter.api.Assertions.assertArrayEquals;
import static org.junit.jupiter.api.Assertions.assertEquals;
import static org.junit.jupiter.api.Assertions.assertThrows;
import static org.junit.jupiter.api.Assertions.assertTrue;

import java.nio.file.Files;
import java.nio.file.Path;
import java.util.Random;

import org.junit.jupiter.api.Test;
import org.junit.jupiter.api.io.TempDir;

import jointppo.microrts.TestAgents;

/**
 * The play-only Policy (libjointppo_policy_jni.so, no libtorch) on the committed microRTS model
 * and on its export: it acts as the libtorch Agent does, refuses bad input with the exceptions
 * Agent throws, and the JVM goes on.
 */
class PolicyTest {
    static final int ROWS = 3;

    /** Sparse 0/1 planes, as the microRTS encoder gives. */
    static float[] obs(int rows, int obsDim, Random rng) {
        float[] o = new float[rows * obsDim];
        for (int i = 0; i < o.length; i++) {
            o[i] = rng.nextFloat() < 0.1f ? 1f : 0f;
        }
        return o;
    }

    /** Masks in the microRTS layout: 100 cells, then each cell's 78 unit-action entries; a few units free. */
    static boolean[] masks(int rows, int maskLen, Random rng) {
        boolean[] m = new boolean[rows * maskLen];
        int cells = 100;
        int unit = (maskLen - cells) / cells;
        for (int r = 0; r < rows; r++) {
            int base = r * maskLen;
            for (int u = 0; u < 3; u++) {
                int cell = rng.nextInt(cells);
                m[base + cell] = true;
                int at = base + cells + cell * unit;
                m[at] = true; // the action type NOOP
                for (int j = 1; j < unit; j++) {
                    m[at + j] = rng.nextFloat() < 0.3f;
                }
            }
        }
        return m;
    }

    @Test
    void theCommittedModelAndItsExportActAsTheAgent(@TempDir Path dir) {
        Path exported = dir.resolve("policy.safetensors");
        Random rng = new Random(7);
        try (Agent agent = Agent.load(TestAgents.committedModel())) {
            agent.exportPolicy(exported);
            assertTrue(Files.isRegularFile(exported));
            float[] o = obs(ROWS, agent.obsDim(), rng);
            boolean[] m = masks(ROWS, agent.maskLen(), rng);
            float[] expected = agent.actGreedy(o, m).actions();
            for (Path file : new Path[] {TestAgents.committedModel(), exported}) {
                try (Policy policy = Policy.load(file)) {
                    assertEquals(agent.obsDim(), policy.obsDim());
                    assertEquals(agent.maskLen(), policy.maskLen());
                    assertEquals(agent.numSubActions(), policy.numSubActions());
                    Action greedy = policy.actGreedy(o, m);
                    assertArrayEquals(expected, greedy.actions(), file + ": greedy actions");
                    assertEquals(0, greedy.logp().length);
                    // One row alone acts as in the batch.
                    float[] one = policy.actGreedy(java.util.Arrays.copyOfRange(o, 0, policy.obsDim()),
                            java.util.Arrays.copyOfRange(m, 0, policy.maskLen())).actions();
                    assertArrayEquals(java.util.Arrays.copyOfRange(expected, 0, policy.numSubActions()), one);
                    // Sampled actions: a free unit's cell, reproducible from a seed.
                    policy.seed(5);
                    Action sampled = policy.act(o, m);
                    assertEquals(ROWS * policy.numSubActions(), sampled.actions().length);
                    for (int r = 0; r < ROWS; r++) {
                        assertTrue(m[r * policy.maskLen() + sampled.choice(r, 0)], "a legal cell");
                    }
                    policy.seed(5);
                    assertArrayEquals(sampled.actions(), policy.act(o, m).actions());
                }
            }
        }
    }

    /**
     * The committed model relabelled as format version 1 (no checksum) with one weight byte
     * changed: refused by Policy.load and Agent.load alike, naming the command that upgrades it.
     */
    @Test
    void aFileRelabelledAsVersion1IsRefused(@TempDir Path dir) throws Exception {
        byte[] bytes = Files.readAllBytes(TestAgents.committedModel());
        int n = (int) java.nio.ByteBuffer.wrap(bytes, 0, 8).order(java.nio.ByteOrder.LITTLE_ENDIAN).getLong();
        String header = new String(bytes, 8, n, java.nio.charset.StandardCharsets.UTF_8);
        String relabelled = header.replace("\"format_version\":\"2\"", "\"format_version\":\"1\"")
                .replaceAll(",?\"checksum\":\"fnv1a64:[0-9a-f]+\"", "");
        assertTrue(!relabelled.equals(header) && !relabelled.contains("checksum"), "relabelled");
        byte[] padded = (relabelled + " ".repeat(n - relabelled.length())).getBytes(java.nio.charset.StandardCharsets.UTF_8);
        System.arraycopy(padded, 0, bytes, 8, n);
        bytes[bytes.length - 1] ^= 1; // an edit no checksum catches now
        Path old = Files.write(dir.resolve("v1.safetensors"), bytes);
        JointPpoException e = assertThrows(JointPpoException.class, () -> Policy.load(old));
        assertTrue(e.getMessage().contains("jointppo upgrade"), e.getMessage());
        e = assertThrows(JointPpoException.class, () -> Agent.load(old));
        assertTrue(e.getMessage().contains("jointppo upgrade"), e.getMessage());
    }

    /** Several mask rows on one observation: each row's greedy action is actGreedy's under that mask. */
    @Test
    void actEachMaskDrawsEveryMaskRowFromOnePass() {
        Random rng = new Random(11);
        try (Policy policy = Policy.load(TestAgents.committedModel())) {
            int ml = policy.maskLen();
            float[] o = obs(1, policy.obsDim(), rng);
            boolean[] m = masks(ROWS, ml, rng);
            Action each = policy.actEachMask(o, m, true);
            Action sampled = policy.actEachMask(o, m, false);
            for (int r = 0; r < ROWS; r++) {
                boolean[] row = java.util.Arrays.copyOfRange(m, r * ml, (r + 1) * ml);
                Action alone = policy.actGreedy(o, row);
                for (int j = 0; j < policy.numSubActions(); j++) {
                    assertEquals(alone.choice(0, j), each.choice(r, j), "row " + r + ", head " + j);
                }
                assertTrue(row[sampled.choice(r, 0)], "a legal cell");
            }
            IllegalArgumentException e = assertThrows(IllegalArgumentException.class,
                    () -> policy.actEachMask(obs(2, policy.obsDim(), rng), m, true));
            assertTrue(e.getMessage().contains("one observation"), e.getMessage());
            e = assertThrows(IllegalArgumentException.class, () -> policy.actEachMask(o, new boolean[ml + 1], true));
            assertTrue(e.getMessage().contains("masks"), e.getMessage());
        }
    }

    @Test
    void badInputIsAnExceptionAndThePolicyGoesOn(@TempDir Path dir) throws Exception {
        Random rng = new Random(3);
        Policy policy = Policy.load(TestAgents.committedModel());
        int d = policy.obsDim();
        int ml = policy.maskLen();
        float[] o = obs(1, d, rng);
        boolean[] m = masks(1, ml, rng);
        float[] before = policy.actGreedy(o, m).actions();

        IllegalArgumentException e = assertThrows(IllegalArgumentException.class,
                () -> policy.actGreedy(new float[d - 1], m));
        assertTrue(e.getMessage().contains("obs"), e.getMessage());
        e = assertThrows(IllegalArgumentException.class, () -> policy.act(o, new boolean[ml + 1]));
        assertTrue(e.getMessage().contains("masks"), e.getMessage());
        assertThrows(IllegalArgumentException.class, () -> policy.act(null, m));
        assertThrows(IllegalArgumentException.class, () -> policy.act(o, null));
        float[] nan = o.clone();
        nan[5] = Float.NaN;
        e = assertThrows(IllegalArgumentException.class, () -> policy.actGreedy(nan, m));
        assertTrue(e.getMessage().contains("finite"), e.getMessage());
        // No legal choice anywhere: every head takes no part (0), as in the agent.
        assertArrayEquals(new float[policy.numSubActions()], policy.act(o, new boolean[ml]).actions());
        for (float t : new float[] {0f, -1f, Float.NaN, Float.POSITIVE_INFINITY, Float.MIN_VALUE, 1e-40f,
                1e-5f, 1e5f, Float.MAX_VALUE}) {
            e = assertThrows(IllegalArgumentException.class, () -> policy.setTemperature(t));
            assertTrue(e.getMessage().contains("temperature"), e.getMessage());
        }
        assertArrayEquals(before, policy.actGreedy(o, m).actions(), "still acts as before");

        // Files that are no policy: a missing one, garbage, a truncated copy.
        assertThrows(JointPpoException.class, () -> Policy.load(dir.resolve("missing.safetensors")));
        Path garbage = dir.resolve("garbage.safetensors");
        Files.write(garbage, new byte[] {1, 2, 3, 4, 5, 6, 7, 8, 9});
        assertThrows(JointPpoException.class, () -> Policy.load(garbage));
        Path truncated = dir.resolve("truncated.safetensors");
        byte[] bytes = Files.readAllBytes(TestAgents.committedModel());
        Files.write(truncated, java.util.Arrays.copyOf(bytes, bytes.length / 2));
        assertThrows(JointPpoException.class, () -> Policy.load(truncated));
        assertThrows(IllegalArgumentException.class, () -> Policy.load(null));

        policy.close();
        policy.close(); // closing twice is fine
        assertThrows(IllegalStateException.class, () -> policy.actGreedy(o, m));
    }
}
