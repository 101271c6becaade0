package jointppo.microrts;

import java.nio.charset.StandardCharsets;
import java.security.MessageDigest;
import java.security.NoSuchAlgorithmException;
import java.util.ArrayList;
import java.util.HexFormat;
import java.util.List;

import rts.PhysicalGameState;
import rts.units.Unit;

/**
 * What identifies a map from inside a game, where microRTS never names it: its size, its walls,
 * and where its bases and resources stand (the units that never move), as {@code "WxH-"} and 12
 * hex digits of a SHA-256 over them. Workers and built units are left out, so a game seen first
 * after a few cycles still matches; a base destroyed or a resource mined out changes it, which
 * only a game that is well under way can show.
 */
public final class MapFingerprint {
    private MapFingerprint() {}

    /** The fingerprint of the map {@code pgs} is a game on. */
    public static String of(PhysicalGameState pgs) {
        int w = pgs.getWidth();
        int h = pgs.getHeight();
        StringBuilder text = new StringBuilder(w * h + 64);
        for (int y = 0; y < h; y++) {
            for (int x = 0; x < w; x++) {
                text.append(pgs.getTerrain(x, y) == PhysicalGameState.TERRAIN_WALL ? '#' : '.');
            }
        }
        List<String> fixed = new ArrayList<>();
        for (Unit u : pgs.getUnits()) {
            if (u.getType().isResource || u.getType().name.equals("Base")) {
                fixed.add(u.getType().name + "@" + u.getX() + "," + u.getY() + ":" + u.getPlayer());
            }
        }
        fixed.sort(null);
        text.append('|').append(String.join(";", fixed));
        try {
            byte[] digest = MessageDigest.getInstance("SHA-256").digest(text.toString().getBytes(StandardCharsets.UTF_8));
            return w + "x" + h + "-" + HexFormat.of().formatHex(digest, 0, 6);
        } catch (NoSuchAlgorithmException e) {
            throw new IllegalStateException("this JVM has no SHA-256", e);
        }
    }
}
