package jointppo;

import java.util.Collections;
import java.util.LinkedHashMap;
import java.util.Map;

import com.google.gson.JsonElement;
import com.google.gson.JsonObject;
import com.google.gson.JsonParser;

/**
 * The learner's counters and its latest update's statistics (the core's {@code Stats}), with
 * the JSON they were read from, for metrics files. Unmeasured values are NaN. Read it once per
 * update (when {@link Agent#observe} returns true, or in {@link AsyncTraining}'s listener), not
 * every step: it parses JSON.
 *
 * @param unclippedByKind the unclipped fractions the latest update measured under each loss
 *     kind, keyed by kind name ({@code "compound"}, {@code "sub-action"}, {@code "mix-ratio"},
 *     {@code "mix-loss"}); empty before the first update
 */
public record Stats(
        long globalStep,
        long updates,
        long episodes,
        double episodicReturnMean,
        double policyLoss,
        double valueLoss,
        double entropy,
        double approxKl,
        double clipFrac,
        double unclippedSampleFrac,
        double unclippedElementFrac,
        Map<String, Unclipped> unclippedByKind,
        double explainedVariance,
        double learningRate,
        String json) {

    /** The fraction of samples and of active (sample, sub-action) elements whose gradient clipping did not cut. */
    public record Unclipped(double sampleFrac, double elementFrac) {}

    /** Reads the JSON of the core's {@code Stats} (what {@link Agent#stats} and {@link AsyncTraining} report). */
    public static Stats fromJson(String json) {
        JsonObject s = JsonParser.parseString(json).getAsJsonObject();
        JsonObject u = s.getAsJsonObject("last_update");
        return new Stats(
                s.get("global_step").getAsLong(),
                s.get("updates").getAsLong(),
                s.get("episodes").getAsLong(),
                number(s, "episodic_return_mean"),
                number(u, "policy_loss"),
                number(u, "value_loss"),
                number(u, "entropy"),
                number(u, "approx_kl"),
                number(u, "clip_frac"),
                number(u, "unclipped_sample_frac"),
                number(u, "unclipped_element_frac"),
                byKind(u.get("unclipped_by_kind")),
                number(u, "explained_variance"),
                number(u, "lr"),
                json);
    }

    /** {@code {"compound": {"sample_frac": .., "element_frac": ..}, ...}}, in the JSON's order. */
    private static Map<String, Unclipped> byKind(JsonElement e) {
        Map<String, Unclipped> out = new LinkedHashMap<>();
        if (e != null && e.isJsonObject()) {
            for (Map.Entry<String, JsonElement> kind : e.getAsJsonObject().entrySet()) {
                JsonObject f = kind.getValue().getAsJsonObject();
                out.put(kind.getKey(), new Unclipped(number(f, "sample_frac"), number(f, "element_frac")));
            }
        }
        return Collections.unmodifiableMap(out);
    }

    private static double number(JsonObject o, String key) {
        JsonElement e = o.get(key);
        return e == null || e.isJsonNull() ? Double.NaN : e.getAsDouble();
    }
}
