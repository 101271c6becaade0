package jointppo;

import static org.junit.jupiter.api.Assertions.assertArrayEquals;
import static org.junit.jupiter.api.Assertions.assertEquals;
import static org.junit.jupiter.api.Assertions.assertFalse;
import static org.junit.jupiter.api.Assertions.assertNull;
import static org.junit.jupiter.api.Assertions.assertThrows;
import static org.junit.jupiter.api.Assertions.assertTrue;

import java.io.IOException;
import java.net.URL;
import java.net.URLClassLoader;
import java.nio.charset.StandardCharsets;
import java.nio.file.Files;
import java.nio.file.Path;
import java.security.MessageDigest;
import java.util.ArrayList;
import java.util.HexFormat;
import java.util.List;
import java.util.concurrent.ExecutorService;
import java.util.concurrent.Executors;
import java.util.concurrent.Future;
import java.util.stream.Stream;

import org.junit.jupiter.api.Test;
import org.junit.jupiter.api.io.TempDir;

/** The natives extraction of NativeLibrary, over fake natives (files, not loadable libraries). */
class NativeLibraryTest {
    @TempDir
    Path tmp;

    private static String sha256(byte[] b) throws Exception {
        return HexFormat.of().formatHex(MessageDigest.getInstance("SHA-256").digest(b));
    }

    /** A class path folder with natives: libdep.so and libfake.so, indexed by libfake.so.files. */
    private ClassLoader natives(byte[] dep, byte[] lib, String depSha) throws Exception {
        Path dir = tmp.resolve("cp/jointppo/native/linux-x86_64");
        Files.createDirectories(dir);
        Files.write(dir.resolve("libdep.so"), dep);
        Files.write(dir.resolve("libfake.so"), lib);
        Files.writeString(dir.resolve("libfake.so.files"),
                depSha + "  libdep.so\n" + sha256(lib) + "  libfake.so\n", StandardCharsets.UTF_8);
        return new URLClassLoader(new URL[] {tmp.resolve("cp").toUri().toURL()}, null);
    }

    @Test
    void extractsOnceIntoADirectoryKeyedByTheIndex() throws Exception {
        byte[] dep = "dependency".getBytes(StandardCharsets.UTF_8);
        byte[] lib = "library".getBytes(StandardCharsets.UTF_8);
        ClassLoader cl = natives(dep, lib, sha256(dep));
        Path cache = tmp.resolve("cache");
        Path got = NativeLibrary.extract(cl, "libfake.so", cache);
        byte[] index = Files.readAllBytes(tmp.resolve("cp/jointppo/native/linux-x86_64/libfake.so.files"));
        assertEquals(cache.resolve(sha256(index)).resolve("libfake.so"), got);
        assertArrayEquals(lib, Files.readAllBytes(got));
        assertArrayEquals(dep, Files.readAllBytes(got.resolveSibling("libdep.so")));
        assertTrue(Files.isRegularFile(got.resolveSibling(".complete")));
        try (Stream<Path> s = Files.list(got.getParent())) {
            assertFalse(s.anyMatch(p -> p.toString().endsWith(".tmp")), "temporary files left");
        }
        // Again: found, not written again.
        long before = Files.getLastModifiedTime(got).toMillis();
        Files.setLastModifiedTime(got, java.nio.file.attribute.FileTime.fromMillis(before - 60_000));
        assertEquals(got, NativeLibrary.extract(cl, "libfake.so", cache));
        assertEquals(before - 60_000, Files.getLastModifiedTime(got).toMillis());
    }

    @Test
    void noIndexIsNoNatives() throws Exception {
        ClassLoader cl = natives(new byte[] {1}, new byte[] {2}, sha256(new byte[] {1}));
        assertNull(NativeLibrary.extract(cl, "libother.so", tmp.resolve("cache")));
    }

    @Test
    void aWrongChecksumIsRefusedAndLeavesNothing() throws Exception {
        byte[] dep = "dependency".getBytes(StandardCharsets.UTF_8);
        ClassLoader cl = natives(dep, "library".getBytes(StandardCharsets.UTF_8), sha256("other".getBytes()));
        Path cache = tmp.resolve("cache");
        IOException e = assertThrows(IOException.class, () -> NativeLibrary.extract(cl, "libfake.so", cache));
        assertTrue(e.getMessage().contains("libdep.so has sha256"), e.getMessage());
        try (Stream<Path> s = Files.walk(cache)) {
            assertFalse(s.anyMatch(Files::isRegularFile), "files left after a failed extraction");
        }
    }

    @Test
    void concurrentExtractionsAgree() throws Exception {
        byte[] dep = new byte[1 << 20];
        new java.util.Random(7).nextBytes(dep);
        byte[] lib = "library".getBytes(StandardCharsets.UTF_8);
        ClassLoader cl = natives(dep, lib, sha256(dep));
        Path cache = tmp.resolve("cache");
        ExecutorService pool = Executors.newFixedThreadPool(4);
        try {
            List<Future<Path>> all = new ArrayList<>();
            for (int i = 0; i < 8; i++) {
                all.add(pool.submit(() -> NativeLibrary.extract(cl, "libfake.so", cache)));
            }
            Path first = all.get(0).get();
            for (Future<Path> f : all) {
                assertEquals(first, f.get());
            }
            assertArrayEquals(dep, Files.readAllBytes(first.resolveSibling("libdep.so")));
        } finally {
            pool.shutdownNow();
        }
    }

    @Test
    void aMissingExplicitPathNamesTheProperty() {
        String old = System.getProperty("jointppo.policy.library.path");
        System.setProperty("jointppo.policy.library.path", tmp.resolve("nowhere.so").toString());
        try {
            // A fresh instance: in this JVM, PolicyTest may have loaded POLICY already.
            NativeLibrary policy =
                    new NativeLibrary("jointppo_policy_jni", NativeLibrary.POLICY_PROPERTY, "jointppo-policy-jni");
            UnsatisfiedLinkError e = assertThrows(UnsatisfiedLinkError.class, policy::load);
            assertTrue(e.getMessage().contains("-Djointppo.policy.library.path"), e.getMessage());
        } finally {
            if (old == null) {
                System.clearProperty("jointppo.policy.library.path");
            } else {
                System.setProperty("jointppo.policy.library.path", old);
            }
        }
    }
}
