package jointppo.microrts;

/**
 * Turns SIGTERM and SIGINT (the JVM's shutdown) into a request the training loop answers at its
 * next tick: it saves a checkpoint and returns, and only then may the JVM go on to exit. Without
 * it the JVM would unload libtorch under an update in progress and crash.
 */
final class StopSignal {
    /** How long shutdown waits for the loop to reach its checkpoint. */
    private static final long WAIT_MILLIS = 120_000;

    private volatile boolean requested;
    private final Object lock = new Object();
    private boolean finished;
    private final Thread hook;

    private StopSignal() {
        hook = new Thread(this::awaitLoop, "jointppo-stop");
    }

    /** A stop signal registered as a shutdown hook until {@link #done}. */
    static StopSignal install() {
        StopSignal s = new StopSignal();
        Runtime.getRuntime().addShutdownHook(s.hook);
        return s;
    }

    boolean requested() {
        return requested;
    }

    /** The loop is past its last native call: shutdown may go on, and the hook is no longer needed. */
    void done() {
        synchronized (lock) {
            finished = true;
            lock.notifyAll();
        }
        try {
            Runtime.getRuntime().removeShutdownHook(hook);
        } catch (IllegalStateException shuttingDown) {
            // The hook is running; it returns now that the loop is done.
        }
    }

    private void awaitLoop() {
        requested = true;
        long deadline = System.currentTimeMillis() + WAIT_MILLIS;
        synchronized (lock) {
            while (!finished && System.currentTimeMillis() < deadline) {
                try {
                    lock.wait(Math.max(1, deadline - System.currentTimeMillis()));
                } catch (InterruptedException e) {
                    return;
                }
            }
        }
    }
}
