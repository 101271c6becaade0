package jointppo.microrts;

import java.nio.file.Path;
import java.util.Arrays;
import java.util.List;
import java.util.Locale;
import java.util.Set;

import jointppo.Agent;
import rts.units.UnitTypeTable;

/**
 * Behaviour cloning as a bootstrap before PPO: records an expert bot's games against each
 * opponent from each seat on each map ({@link Demonstrations}; maps of several sizes laid out on
 * their canvas, as {@code Train} lays them out, for a gridnet), trains a new or resumed agent's actor on
 * them ({@link Agent#imitate}) and saves it, a checkpoint {@code Train --resume} goes on from
 * (give it the {@code --envs} and {@code --num-steps} of that run).
 */
public final class Imitate {
    static final String USAGE = """
            usage: Imitate --out FILE --expert coacai [--opponent coacai[,workerrush,...]] [--seat both|0|1]
                           [--map 10x10[,MAP,...]] [--games 2] [--max-cycles N] [--noise 0] [--epochs 10] [--minibatch 256]
                           [--resume CKPT | --network mlp|cnn|gridnet --envs 24 --num-steps 256 --steps N --seed 1]
                           [--set key.path=value ...]
              --games per map, opponent and seat; --max-cycles defaults to the competition's limit for each map;
              --map as Train's: several, comma-separated, of several sizes for a gridnet only;
              --noise: the probability that an expert's unit action is replaced in play by a random legal one
              (its row keeps the expert's choice), so that games of deterministic bots part ways (drawn from --seed);
              the agent's learning rate and gradient clip are its config's (--set ppo.learning_rate=...)""";
    static final Set<String> OPTIONS = Set.of("out", "expert", "opponent", "seat", "map", "games", "max-cycles", "noise",
            "epochs", "minibatch", "resume", "network", "envs", "num-steps", "steps", "seed", "loss", "w", "clip");

    private Imitate() {}

    public static void main(String[] args) throws Exception {
        CommandLine.run(USAGE, () -> {
            CommandLine cl = new CommandLine(args, OPTIONS, Set.of());
            run(cl);
        });
    }

    static void run(CommandLine cl) throws Exception {
        Path out = Path.of(cl.required("out"));
        Opponent expert = Opponent.parse(cl.required("expert"));
        List<GameMap> maps = Arrays.stream(cl.get("map", "10x10").split(",")).map(String::trim)
                .map(GameMap::parse).toList();
        Train.checkSizes(cl, maps);
        int games = cl.getInt("games", 2);
        int epochs = cl.getInt("epochs", 10);
        int minibatch = cl.getInt("minibatch", 256);
        double noise = cl.getFloat("noise", 0f);
        long seed = cl.getLong("seed", 1);
        if (games < 1 || (cl.has("max-cycles") && cl.getInt("max-cycles", 0) < 1)) {
            throw new IllegalArgumentException("--games and --max-cycles must be at least 1");
        }
        UnitTypeTable utt = new UnitTypeTable();
        Path home = MicrortsHome.locate();
        Demonstrations d = new Demonstrations(Canvas.of(maps));
        for (GameMap map : maps) {
            int maxCycles = cl.getInt("max-cycles", map.competitionCycles());
            for (String name : cl.get("opponent", "coacai").split(",")) {
                Opponent opponent = Opponent.parse(name.trim());
                for (Seat seat : Seat.parse(cl.get("seat", "both"), "--seat")) {
                    int rows = d.record(home, utt, map, expert, opponent, seat, games, maxCycles, noise, seed++);
                    System.out.printf(Locale.ROOT, "%s as player %d against %s on %s: %d rows%n", expert.cliName(),
                            seat.player(), opponent.cliName(), map.name(), rows);
                }
            }
        }
        // All games at once: batch by batch, the last ones would wash out the first.
        try (Agent agent = Train.agentFor(cl, maps, Train.overrides(cl, maps, cl.getInt("envs", 24)))) {
            float loss = agent.imitate(d.obs(), d.masks(), d.actions(), epochs, minibatch);
            System.out.printf(Locale.ROOT, "%d rows (%d expert actions the masks forbid left out), %d epochs: loss %.4f%n",
                    d.rows(), d.skipped(), epochs, loss);
            agent.save(out);
            System.out.println("wrote " + out + " (resume it with Train --resume " + out + ")");
        }
    }
}
