package jointppo.microrts;

import java.nio.file.Path;
import java.util.ArrayList;
import java.util.List;
import java.util.Random;
import java.util.Set;

import ai.core.AI;
import rts.GameState;
import rts.PhysicalGameState;
import rts.PlayerAction;
import rts.ResourceUsage;
import rts.UnitAction;
import rts.units.Unit;
import rts.units.UnitTypeTable;
import util.Pair;

/**
 * Another player's choices as rows the agent learns from ({@link jointppo.Agent#imitate}): the
 * games of an expert bot, and for each unit action it issued, the observation and masks the
 * agent would have seen in its seat and the action in the agent's encoding (source cell, type,
 * the type's parameter). Every unit of a cycle is recorded against the cycle's state (the agent
 * in play sees the state after its earlier choices: close enough for a bootstrap). Actions the
 * agent's masks would not allow are left out, and counted.
 *
 * <p>The scripted bots and CoacAI are deterministic, so every game of one pairing is the same
 * game: more games add no new states. With a {@code noise} above 0, each unit action the expert
 * issues is, with that probability, replaced in play by one of the unit's legal actions drawn at
 * random (the row still holds the expert's choice): the games part ways, and the rows include the
 * states a learner's mistakes lead to, labelled with what the expert does there.
 */
public final class Demonstrations {
    private final int obsDim;
    private final int maskLen;
    private final List<float[]> obs = new ArrayList<>();
    private final List<boolean[]> masks = new ArrayList<>();
    private final List<int[]> actions = new ArrayList<>();
    private int skipped;

    private final Canvas canvas;
    /** The most entries one Java array holds (the VMs' limit, a little under 2^31). */
    static final long MAX_ARRAY = Integer.MAX_VALUE - 8;
    /** The most entries {@link #masks} may hold: {@link #MAX_ARRAY}, less in tests. */
    private final long maxEntries;

    /** No rows yet, for maps that fit on {@code canvas} (each row laid out on it, as training lays out its maps). */
    public Demonstrations(Canvas canvas) {
        this(canvas, MAX_ARRAY);
    }

    /** As above, refusing more rows than {@code maxEntries} mask entries hold. */
    Demonstrations(Canvas canvas, long maxEntries) {
        this.maxEntries = maxEntries;
        this.canvas = canvas;
        this.obsDim = canvas.obsDim();
        this.maskLen = canvas.maskLen();
    }

    /**
     * Adds {@code games} games on {@code map} of {@code expert} in {@code seat} against
     * {@code opponent}, each at most {@code maxCycles} cycles, the expert's actions replaced in
     * play with probability {@code noise} (drawn from {@code seed}); returns the rows they gave.
     */
    public int record(Path micrortsHome, UnitTypeTable utt, GameMap map, Opponent expert, Opponent opponent, Seat seat,
            int games, int maxCycles, double noise, long seed) throws Exception {
        canvas.checkFits("map " + map.name(), map.height(), map.width());
        if (!(noise >= 0 && noise <= 1)) {
            throw new IllegalArgumentException("noise must be in [0, 1], got " + noise);
        }
        int before = rows();
        int p = seat.player();
        Random random = new Random(seed);
        for (int g = 0; g < games; g++) {
            GameState gs = new GameState(PhysicalGameState.load(micrortsHome.resolve(map.path()).toString(), utt), utt);
            AI[] bots = {expert.create(utt), opponent.create(utt)};
            boolean over = false;
            while (!over && gs.getTime() < maxCycles) {
                PlayerAction mine = bots[0].getAction(p, gs);
                PlayerAction theirs = bots[1].getAction(1 - p, gs);
                add(gs, mine, p, seat, utt);
                gs.issueSafe(noise > 0 ? perturbed(mine, gs, noise, random) : mine);
                gs.issueSafe(theirs);
                over = gs.cycle();
            }
        }
        return rows() - before;
    }

    /**
     * {@code issued} with each unit's action replaced, with probability {@code noise}, by a random
     * legal one; a random one that would clash with what is already claimed (resources, cells, by
     * ongoing actions or earlier units) gives way to the expert's, and an expert's that then
     * clashes to a one-cycle wait.
     */
    private static PlayerAction perturbed(PlayerAction issued, GameState gs, double noise, Random random) {
        PhysicalGameState pgs = gs.getPhysicalGameState();
        ResourceUsage claimed = gs.getResourceUsage().clone();
        PlayerAction played = new PlayerAction();
        for (Pair<Unit, UnitAction> ua : issued.getActions()) {
            Unit u = ua.m_a;
            UnitAction action = ua.m_b;
            if (random.nextDouble() < noise) {
                List<UnitAction> legal = u.getUnitActions(gs);
                if (!legal.isEmpty()) {
                    action = legal.get(random.nextInt(legal.size()));
                }
            }
            for (UnitAction fallback : new UnitAction[] {ua.m_b, new UnitAction(UnitAction.TYPE_NONE, 1)}) {
                if (action.resourceUsage(u, pgs).consistentWith(claimed, gs)) {
                    break;
                }
                action = fallback;
            }
            ResourceUsage needs = action.resourceUsage(u, pgs);
            claimed.merge(needs);
            played.addUnitAction(u, action);
            played.getResourceUsage().merge(needs);
        }
        return played;
    }

    /** The rows of one cycle: every unit action the expert issued to a free unit of its own. */
    private void add(GameState gs, PlayerAction issued, int player, Seat seat, UnitTypeTable utt) {
        int w = gs.getPhysicalGameState().getWidth();
        int h = gs.getPhysicalGameState().getHeight();
        int cells = w * h;
        int radius = utt.getMaxAttackRange() * 2 + 1;
        Set<Unit> free = ActionMasks.freeUnits(gs, player);
        if (free.isEmpty()) {
            return;
        }
        boolean[] mask = new boolean[maskLen];
        ActionMasks.write(mask, 0, canvas, h, w, ActionMasks.cellsOf(free, w),
                ActionMasks.unitMasks(free, gs, utt, radius), seat);
        float[] seen = new float[obsDim];
        ObservationEncoder.encode(gs.getMatrixObservation(player), seat, canvas, seen, 0);
        for (Pair<Unit, UnitAction> ua : issued.getActions()) {
            if (!free.contains(ua.m_a)) {
                continue;
            }
            int[] action = encode(ua.m_a, ua.m_b, w, radius);
            if (action == null) {
                skipped++;
                continue;
            }
            seat.turnAction(action, cells);
            action[0] = canvas.place(action[0], w);
            if (!legal(mask, canvas.cells(), action)) {
                skipped++;
                continue;
            }
            if ((long) (rows() + 1) * maskLen > maxEntries) {
                throw new IllegalStateException("the demonstrations fill the most one array holds (" + rows()
                        + " rows of " + maskLen + " mask entries on the " + canvas.width() + "x" + canvas.height()
                        + " canvas): record fewer games, opponents or maps");
            }
            obs.add(seen);
            masks.add(mask);
            actions.add(action);
        }
    }

    /**
     * {@code ua} of {@code u} in the agent's encoding on the board as it is (the inverse of
     * microRTS's {@code UnitAction.fromActionArray}), or null for an attack beyond the
     * {@code radius x radius} window.
     */
    static int[] encode(Unit u, UnitAction ua, int width, int radius) {
        int[] a = new int[MicroRtsVecEnv.SUB_ACTIONS];
        a[0] = u.getY() * width + u.getX();
        a[1] = ua.getType();
        switch (ua.getType()) {
            case UnitAction.TYPE_MOVE -> a[2] = ua.getDirection();
            case UnitAction.TYPE_HARVEST -> a[3] = ua.getDirection();
            case UnitAction.TYPE_RETURN -> a[4] = ua.getDirection();
            case UnitAction.TYPE_PRODUCE -> {
                a[5] = ua.getDirection();
                a[6] = ua.getUnitType().ID;
            }
            case UnitAction.TYPE_ATTACK_LOCATION -> {
                int r = radius / 2;
                int dx = ua.getLocationX() - u.getX() + r;
                int dy = ua.getLocationY() - u.getY() + r;
                if (dx < 0 || dy < 0 || dx >= radius || dy >= radius) {
                    return null;
                }
                a[7] = dy * radius + dx;
            }
            default -> { }
        }
        return a;
    }

    /** Whether {@code action} (as the agent sees it) is legal under {@code mask}: its cell, type and parameter. */
    private static boolean legal(boolean[] mask, int cells, int[] action) {
        if (!mask[action[0]]) {
            return false;
        }
        int unit = cells + action[0] * ActionMasks.UNIT_MASK;
        int type = action[1];
        if (!mask[unit + type]) {
            return false;
        }
        if (type == UnitAction.TYPE_NONE) {
            return true;
        }
        int[] heads = ActionMasks.PARAMETER_HEADS;
        // The parameter heads of each type: move 1, harvest 2, return 3, produce 4 and 5, attack 6.
        int[] used = switch (type) {
            case UnitAction.TYPE_PRODUCE -> new int[] {4, 5};
            case UnitAction.TYPE_ATTACK_LOCATION -> new int[] {6};
            default -> new int[] {type};
        };
        for (int head : used) {
            int offset = unit;
            for (int h = 0; h < head; h++) {
                offset += heads[h];
            }
            if (!mask[offset + action[head + 1]]) {
                return false;
            }
        }
        return true;
    }

    public int rows() {
        return actions.size();
    }

    /** Expert actions the agent's masks would not allow (left out). */
    public int skipped() {
        return skipped;
    }

    /** The observations, {@code [rows * obsDim]}. */
    public float[] obs() {
        float[] out = new float[rows() * obsDim];
        for (int r = 0; r < rows(); r++) {
            System.arraycopy(obs.get(r), 0, out, r * obsDim, obsDim);
        }
        return out;
    }

    /** The masks, {@code [rows * maskLen]}. */
    public boolean[] masks() {
        boolean[] out = new boolean[rows() * maskLen];
        for (int r = 0; r < rows(); r++) {
            System.arraycopy(masks.get(r), 0, out, r * maskLen, maskLen);
        }
        return out;
    }

    /** The actions, {@code [rows * 8]}. */
    public float[] actions() {
        int k = MicroRtsVecEnv.SUB_ACTIONS;
        float[] out = new float[rows() * k];
        for (int r = 0; r < rows(); r++) {
            for (int j = 0; j < k; j++) {
                out[r * k + j] = actions.get(r)[j];
            }
        }
        return out;
    }
}
