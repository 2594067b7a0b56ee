/* A fake libcomedi for maglevd's tests: comedilib's function signatures and struct
 * layouts (include/comedi.h, include/comedilib.h), no kernel driver behind them.
 *
 * comedi_open(path) reads `path` as a description of the card, one directive a line:
 *   driver NAME / board NAME
 *   subdevice TYPE N_CHANNELS MAXDATA [MIN MAX]...   TYPE: ai ao di do dio; the ranges in volts
 *   flags SUBDEV HEX                                 comedi_get_subdevice_flags()
 *   convert_ns SUBDEV NS                             fastest conversion (comedi_get_cmd_generic_timed)
 *   loop AO_SUBDEV AO_CHAN AI_SUBDEV AI_CHAN         the input reads the output's voltage back
 *   value SUBDEV CHAN RAW                            what an unlooped input reads (default maxdata/2)
 *   noise 1                                          unlooped inputs toggle by 1 code per read
 *   fail_insnlist_after N                            insnlist calls after the N-th fail with EIO
 *   fail_insnlist_count K                            ... for K calls (default: all of them)
 *   softcal SUBDEV DIRECTION C0 C1 ORIGIN            a linear soft calibration (DIRECTION 0: to, 1: from physical)
 *   stats PATH                                       counters written there by comedi_close()
 * The counters are also read in-process with fake_comedi_counters(). */
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef unsigned int lsampl_t;
typedef unsigned short sampl_t;

#define CR_CHAN(a) ((a) & 0xffff)
#define CR_RANGE(a) (((a) >> 16) & 0xff)
#define INSN_MASK_WRITE 0x8000000
#define INSN_MASK_READ 0x4000000
#define INSN_READ (0 | INSN_MASK_READ)
#define INSN_WRITE (1 | INSN_MASK_WRITE)

typedef struct comedi_insn_struct {
	unsigned int insn;
	unsigned int n;
	lsampl_t *data;
	unsigned int subdev;
	unsigned int chanspec;
	unsigned int unused[3];
} comedi_insn;

typedef struct comedi_insnlist_struct {
	unsigned int n_insns;
	comedi_insn *insns;
} comedi_insnlist;

typedef struct {
	double min;
	double max;
	unsigned int unit;
} comedi_range;

typedef struct comedi_cmd_struct {
	unsigned int subdev, flags, start_src, start_arg, scan_begin_src, scan_begin_arg, convert_src,
		convert_arg, scan_end_src, scan_end_arg, stop_src, stop_arg;
	unsigned int *chanlist;
	unsigned int chanlist_len;
	sampl_t *data;
	unsigned int data_len;
} comedi_cmd;

#define COMEDI_MAX_NUM_POLYNOMIAL_COEFFICIENTS 4
typedef struct {
	double coefficients[COMEDI_MAX_NUM_POLYNOMIAL_COEFFICIENTS];
	double expansion_origin;
	unsigned order;
} comedi_polynomial_t;

#define MAX_SUBD 8
#define MAX_CHAN 64
#define MAX_RANGE 8

struct subdevice {
	int type, n_chan, n_range;
	lsampl_t maxdata;
	comedi_range range[MAX_RANGE];
	unsigned int flags, convert_ns;
	lsampl_t value[MAX_CHAN];
	int loop_from[MAX_CHAN]; /* ai chan <- (ao subdev << 16 | ao chan) + 1, 0: none */
	int has_softcal[2];
	double softcal[2][3];
};

typedef struct comedi_t_struct {
	char driver[64], board[64], stats[512];
	int n_subd;
	struct subdevice subd[MAX_SUBD];
	int noise;
	long fail_after, fail_count;
	unsigned long counters[4]; /* insnlist calls, insns, reads, writes */
	unsigned int toggle;
} comedi_t;

static int fake_errno;
static comedi_t *last_opened;

static int type_of(const char *s)
{
	const char *names[] = {"unused", "ai", "ao", "di", "do", "dio"};
	for (int k = 0; k < 6; k++)
		if (!strcmp(s, names[k]))
			return k;
	return -1;
}

comedi_t *comedi_open(const char *fn)
{
	FILE *f = fopen(fn, "r");
	if (!f) {
		fake_errno = errno;
		return NULL;
	}
	comedi_t *it = calloc(1, sizeof *it);
	strcpy(it->driver, "fake_comedi");
	strcpy(it->board, "fake");
	it->fail_after = -1;
	it->fail_count = -1;
	char line[1024], word[64];
	while (fgets(line, sizeof line, f)) {
		int pos = 0;
		if (sscanf(line, "%63s %n", word, &pos) < 1 || word[0] == '#')
			continue;
		char *rest = line + pos;
		if (!strcmp(word, "driver"))
			sscanf(rest, "%63s", it->driver);
		else if (!strcmp(word, "board"))
			sscanf(rest, "%63s", it->board);
		else if (!strcmp(word, "stats"))
			sscanf(rest, "%511s", it->stats);
		else if (!strcmp(word, "noise"))
			it->noise = atoi(rest);
		else if (!strcmp(word, "fail_insnlist_after"))
			it->fail_after = atol(rest);
		else if (!strcmp(word, "fail_insnlist_count"))
			it->fail_count = atol(rest);
		else if (!strcmp(word, "subdevice") && it->n_subd < MAX_SUBD) {
			struct subdevice *s = &it->subd[it->n_subd++];
			char type[16];
			int n;
			sscanf(rest, "%15s %d %u %n", type, &s->n_chan, &s->maxdata, &n);
			s->type = type_of(type);
			rest += n;
			double lo, hi;
			while (s->n_range < MAX_RANGE && sscanf(rest, "%lf %lf %n", &lo, &hi, &n) == 2) {
				s->range[s->n_range].min = lo;
				s->range[s->n_range].max = hi;
				s->n_range++;
				rest += n;
			}
			for (int c = 0; c < MAX_CHAN; c++)
				s->value[c] = s->maxdata / 2;
		} else if (!strcmp(word, "flags")) {
			int sd;
			unsigned int v;
			if (sscanf(rest, "%d %x", &sd, &v) == 2 && sd < it->n_subd)
				it->subd[sd].flags = v;
		} else if (!strcmp(word, "convert_ns")) {
			int sd;
			unsigned int v;
			if (sscanf(rest, "%d %u", &sd, &v) == 2 && sd < it->n_subd)
				it->subd[sd].convert_ns = v;
		} else if (!strcmp(word, "loop")) {
			int aos, aoc, ais, aic;
			if (sscanf(rest, "%d %d %d %d", &aos, &aoc, &ais, &aic) == 4 && ais < it->n_subd && aic < MAX_CHAN)
				it->subd[ais].loop_from[aic] = ((aos << 16) | aoc) + 1;
		} else if (!strcmp(word, "value")) {
			int sd, c;
			unsigned int v;
			if (sscanf(rest, "%d %d %u", &sd, &c, &v) == 3 && sd < it->n_subd && c < MAX_CHAN)
				it->subd[sd].value[c] = v;
		} else if (!strcmp(word, "softcal")) {
			int sd, dir;
			double c0, c1, origin;
			if (sscanf(rest, "%d %d %lf %lf %lf", &sd, &dir, &c0, &c1, &origin) == 5 && sd < it->n_subd && dir >= 0 && dir < 2) {
				it->subd[sd].has_softcal[dir] = 1;
				it->subd[sd].softcal[dir][0] = c0;
				it->subd[sd].softcal[dir][1] = c1;
				it->subd[sd].softcal[dir][2] = origin;
			}
		}
	}
	fclose(f);
	last_opened = it;
	return it;
}

int comedi_close(comedi_t *it)
{
	if (it->stats[0]) {
		FILE *f = fopen(it->stats, "w");
		if (f) {
			fprintf(f, "insnlist %lu\ninsns %lu\nreads %lu\nwrites %lu\n", it->counters[0], it->counters[1],
				it->counters[2], it->counters[3]);
			for (int sd = 0; sd < it->n_subd; sd++)
				if (it->subd[sd].type == 2)
					for (int c = 0; c < it->subd[sd].n_chan && c < MAX_CHAN; c++)
						fprintf(f, "ao %d %d %u\n", sd, c, it->subd[sd].value[c]);
			fclose(f);
		}
	}
	if (last_opened == it)
		last_opened = NULL;
	free(it);
	return 0;
}

int comedi_errno(void) { return fake_errno; }
const char *comedi_strerror(int errnum) { return strerror(errnum); }
int comedi_get_n_subdevices(comedi_t *it) { return it->n_subd; }
const char *comedi_get_driver_name(comedi_t *it) { return it->driver; }
const char *comedi_get_board_name(comedi_t *it) { return it->board; }

static struct subdevice *subd(comedi_t *it, unsigned int sd)
{
	if (sd >= (unsigned int)it->n_subd) {
		fake_errno = EINVAL;
		return NULL;
	}
	return &it->subd[sd];
}

int comedi_get_subdevice_type(comedi_t *it, unsigned int sd)
{
	struct subdevice *s = subd(it, sd);
	return s ? s->type : -1;
}

int comedi_find_subdevice_by_type(comedi_t *it, int type, unsigned int start)
{
	for (int sd = start; sd < it->n_subd; sd++)
		if (it->subd[sd].type == type)
			return sd;
	fake_errno = ENODEV;
	return -1;
}

int comedi_get_subdevice_flags(comedi_t *it, unsigned int sd)
{
	struct subdevice *s = subd(it, sd);
	return s ? (int)s->flags : -1;
}

int comedi_get_n_channels(comedi_t *it, unsigned int sd)
{
	struct subdevice *s = subd(it, sd);
	return s ? s->n_chan : -1;
}

lsampl_t comedi_get_maxdata(comedi_t *it, unsigned int sd, unsigned int chan)
{
	struct subdevice *s = subd(it, sd);
	return s && chan < (unsigned int)s->n_chan ? s->maxdata : 0;
}

int comedi_get_n_ranges(comedi_t *it, unsigned int sd, unsigned int chan)
{
	struct subdevice *s = subd(it, sd);
	return s && chan < (unsigned int)s->n_chan ? s->n_range : -1;
}

comedi_range *comedi_get_range(comedi_t *it, unsigned int sd, unsigned int chan, unsigned int range)
{
	struct subdevice *s = subd(it, sd);
	if (!s || chan >= (unsigned int)s->n_chan || range >= (unsigned int)s->n_range)
		return NULL;
	return &s->range[range];
}

int comedi_get_cmd_generic_timed(comedi_t *it, unsigned int sd, comedi_cmd *cmd, unsigned int chanlist_len,
				 unsigned int scan_period_ns)
{
	struct subdevice *s = subd(it, sd);
	(void)scan_period_ns;
	if (!s || !s->convert_ns) {
		fake_errno = EIO;
		return -1;
	}
	memset(cmd, 0, sizeof *cmd);
	cmd->subdev = sd;
	cmd->convert_arg = s->convert_ns;
	cmd->scan_begin_arg = s->convert_ns * chanlist_len;
	cmd->chanlist_len = chanlist_len;
	return 0;
}

/* the loopback's converters are ideal offset-binary ones, LSB = span / 2^bits (comedilib's
 * comedi_to_phys divides by maxdata instead, an approximation of under one code) */
static double to_volts(struct subdevice *s, unsigned int range, lsampl_t raw)
{
	comedi_range *r = &s->range[range];
	return r->min + (r->max - r->min) * raw / ((double)s->maxdata + 1.0);
}

static lsampl_t from_volts(struct subdevice *s, unsigned int range, double v)
{
	comedi_range *r = &s->range[range];
	double x = floor((v - r->min) / (r->max - r->min) * ((double)s->maxdata + 1.0) + 0.5);
	return x < 0 ? 0 : x > s->maxdata ? s->maxdata : (lsampl_t)x;
}

int comedi_do_insnlist(comedi_t *it, comedi_insnlist *il)
{
	it->counters[0]++;
	long call = (long)it->counters[0];
	if (it->fail_after >= 0 && call > it->fail_after && (it->fail_count < 0 || call <= it->fail_after + it->fail_count)) {
		fake_errno = EIO;
		return -1;
	}
	for (unsigned int k = 0; k < il->n_insns; k++) {
		comedi_insn *in = &il->insns[k];
		struct subdevice *s = subd(it, in->subdev);
		unsigned int chan = CR_CHAN(in->chanspec), range = CR_RANGE(in->chanspec);
		if (!s || chan >= (unsigned int)s->n_chan || chan >= MAX_CHAN || range >= (unsigned int)s->n_range) {
			fake_errno = EINVAL;
			return k ? (int)k : -1;
		}
		it->counters[1]++;
		if (in->insn == INSN_WRITE) {
			for (unsigned int j = 0; j < in->n; j++)
				s->value[chan] = in->data[j] > s->maxdata ? s->maxdata : in->data[j];
			it->counters[3] += in->n;
		} else if (in->insn == INSN_READ) {
			lsampl_t raw = s->value[chan];
			if (s->loop_from[chan]) {
				int from = s->loop_from[chan] - 1;
				struct subdevice *o = &it->subd[from >> 16];
				raw = from_volts(s, range, to_volts(o, 0, o->value[from & 0xffff]));
			} else if (it->noise) {
				it->toggle++;
				raw = raw + ((it->toggle & 1) && raw < s->maxdata ? 1 : 0);
			}
			for (unsigned int j = 0; j < in->n; j++)
				in->data[j] = raw;
			it->counters[2] += in->n;
		} else {
			fake_errno = EINVAL;
			return k ? (int)k : -1;
		}
	}
	return (int)il->n_insns;
}

int comedi_do_insn(comedi_t *it, comedi_insn *insn)
{
	comedi_insnlist il = {1, insn};
	return comedi_do_insnlist(it, &il) == 1 ? 1 : -1;
}

/* soft calibration: the calibration "file" is the card itself */
typedef struct { int dummy; } comedi_calibration_t;
static comedi_calibration_t the_calibration;

char *comedi_get_default_calibration_path(comedi_t *it)
{
	for (int sd = 0; sd < it->n_subd; sd++)
		if (it->subd[sd].has_softcal[0] || it->subd[sd].has_softcal[1])
			return strdup("fake-calibration");
	return NULL;
}

comedi_calibration_t *comedi_parse_calibration_file(const char *path)
{
	(void)path;
	return &the_calibration;
}

void comedi_cleanup_calibration(comedi_calibration_t *c) { (void)c; }

int comedi_get_softcal_converter(unsigned subdevice, unsigned channel, unsigned range, int direction,
				 const comedi_calibration_t *calibration, comedi_polynomial_t *p)
{
	(void)channel; (void)range; (void)calibration;
	comedi_t *it = last_opened;
	if (!it || subdevice >= (unsigned)it->n_subd || direction < 0 || direction > 1 ||
	    !it->subd[subdevice].has_softcal[direction]) {
		fake_errno = EINVAL;
		return -1;
	}
	memset(p, 0, sizeof *p);
	p->coefficients[0] = it->subd[subdevice].softcal[direction][0];
	p->coefficients[1] = it->subd[subdevice].softcal[direction][1];
	p->expansion_origin = it->subd[subdevice].softcal[direction][2];
	p->order = 1;
	return 0;
}

/* for the tests: insnlist calls, insns, reads, writes of the card opened last */
int fake_comedi_counters(unsigned long *out)
{
	if (!last_opened)
		return -1;
	memcpy(out, last_opened->counters, sizeof last_opened->counters);
	return 0;
}

/* for the tests: what output `chan` of subdevice `sd` holds now (-1: no such output) */
long fake_comedi_ao(int sd, int chan)
{
	if (!last_opened || sd < 0 || sd >= last_opened->n_subd || chan < 0 || chan >= MAX_CHAN)
		return -1;
	return last_opened->subd[sd].value[chan];
}
